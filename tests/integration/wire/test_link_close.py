"""Closing a link while another thread publishes on it: no error, the session ends."""

import threading

from simulation.processes import free_port
from wire.link import Link, LinkConfig


def test_a_link_closes_while_another_thread_is_publishing_on_it() -> None:
    for _ in range(20):
        link = Link(LinkConfig(listen=[f"tcp/127.0.0.1:{free_port()}"]))
        put = link.publisher("salamander/test/flood")
        started, stop = threading.Event(), threading.Event()

        def flood(put=put, started=started, stop=stop) -> None:
            started.set()
            while not stop.is_set():
                try:
                    put(b"x" * 64)
                except Exception:
                    return

        th = threading.Thread(target=flood)
        th.start()
        started.wait(1.0)
        try:
            link.close()  # must not raise while put() runs in the other thread
        finally:
            stop.set()
            th.join(2.0)
        assert not th.is_alive()
