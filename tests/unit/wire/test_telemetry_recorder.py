"""The recorder: a bounded queue in front of its own writer thread; write errors turn it off."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from wire.log_reader import LogReadError, log_info, read_log
from wire.protocol import LogState
from wire.telemetry import LogError, RateLimitedCounts, Recorder, check_log_dir


def test_records_are_written_by_the_thread_and_read_back(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with Recorder(path) as rec:
        for i in range(50):
            rec.write("/a", {"i": i})
        rec.write("/b", {"x": float("nan")})
    assert [m["i"] for c, _t, m in read_log(path) if c == "/a"] == list(range(50))
    assert [m for c, _t, m in read_log(path) if c == "/b"] == [{"x": None}]
    assert rec.status().state is LogState.RECORDING
    assert rec.status().records == 51


def test_log_info_counts_channels_and_the_time_span(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with Recorder(path) as rec:
        rec.write("/a", {}, t_ns=1_000_000_000)
        rec.write("/a", {}, t_ns=3_500_000_000)
        rec.write("/b", {}, t_ns=2_000_000_000)
    info = log_info(path)
    assert info.channels == {"/a": 2, "/b": 1}
    assert (info.first_ns, info.last_ns, info.span_s) == (1_000_000_000, 3_500_000_000, 2.5)
    assert info.complete


def test_a_file_cut_off_mid_record_reads_up_to_the_cut(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with Recorder(path) as rec:
        for i in range(200):
            rec.write("/a", {"i": i, "pad": "x" * 100})
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2 + 7])  # inside some record, no summary, no footer
    info = log_info(cut)
    assert not info.complete
    assert 90 <= info.channels["/a"] < 200
    assert [m["i"] for _c, _t, m in read_log(cut)] == list(range(info.channels["/a"]))


def test_a_file_that_is_not_mcap_is_an_error_naming_it(tmp_path: Path) -> None:
    bad = tmp_path / "notes.txt"
    bad.write_text("hello, this is not a log at all")
    with pytest.raises(LogReadError, match=r"notes\.txt is not an MCAP log"):
        log_info(bad)
    with pytest.raises(LogReadError, match="cannot open the log"):
        log_info(tmp_path / "missing.mcap")


def test_a_write_error_turns_recording_off_counts_it_and_says_so_on_stderr(capfd) -> None:
    rec = Recorder("/dev/full", flush_s=0.01)  # every write to /dev/full fails with ENOSPC
    rec.write("/a", {"i": 1})
    rec._thread.join(5.0)
    st = rec.status()
    assert (st.state, st.faults) == (LogState.FAILED, 1)
    assert "ENOSPC" in st.error and "/dev/full" in st.error  # type: ignore[operator]
    rec.write("/a", {"i": 2})  # ignored, never raises
    rec.close()
    assert "recording is off for the rest of this run" in capfd.readouterr().err


def test_a_full_queue_drops_and_counts_instead_of_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    reader = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # nobody drains it: the writer blocks
    try:
        rec = Recorder(fifo, queue_size=16)
        for i in range(400):
            rec.write("/a", {"i": i, "pad": "x" * 2000})
        assert rec.status().dropped > 0
    finally:
        os.close(reader)  # the blocked writer now fails (broken pipe) and stops
    rec.close()
    assert rec.status().state is LogState.FAILED


def test_an_unwritable_log_directory_is_an_error_naming_it(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    with pytest.raises(LogError, match=f"log directory {blocker}/logs is not writable"):
        check_log_dir(blocker / "logs")
    with pytest.raises(LogError, match="cannot create the log file"):
        Recorder(blocker / "run.mcap")


def test_check_log_dir_creates_the_directory(tmp_path: Path) -> None:
    d = check_log_dir(tmp_path / "x" / "y")
    assert d.is_dir() and not list(d.iterdir())


def test_the_first_event_of_a_key_is_recorded_at_once_then_one_count_per_interval() -> None:
    r = RateLimitedCounts(1.0)
    assert r.add("stale", 0.0) == 1
    assert [r.add("stale", 0.1 * k) for k in range(1, 10)] == [None] * 9
    assert r.add("stale", 1.0) == 10
    assert r.add("future", 1.0) == 1
    assert r.pending() == {}


@given(st.lists(st.tuples(st.sampled_from("abc"), st.floats(0.0, 0.5)), max_size=200))
def test_recorded_counts_plus_pending_add_up_to_every_event(events) -> None:
    r = RateLimitedCounts(1.0)
    t = 0.0
    recorded: dict[str, int] = {}
    for key, dt in events:
        t += dt
        n = r.add(key, t)
        if n is not None:
            recorded[key] = recorded.get(key, 0) + n
    for key, n in r.pending().items():
        recorded[key] = recorded.get(key, 0) + n  # type: ignore[index]
    expected: dict[str, int] = {}
    for key, _ in events:
        expected[key] = expected.get(key, 0) + 1
    assert recorded == expected


def test_a_record_that_is_not_json_is_dropped_and_recording_goes_on(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with Recorder(path) as rec:
        rec.write("/a", {"bad": object()})
        rec.write("/a", {"i": 1})
    assert [m for _c, _t, m in read_log(path)] == [{"i": 1}]
    assert (rec.status().state, rec.status().dropped) == (LogState.RECORDING, 1)
