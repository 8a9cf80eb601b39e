"""The zenoh configuration every session of the stack opens with."""

from __future__ import annotations

import json

from wire.link import BATCH_BYTES, TRANSPORT_MAX_BYTES, LinkConfig, zenoh_config
from wire.protocol import MAX_MESSAGE_BYTES


def _get(key: str) -> object:
    return json.loads(zenoh_config(LinkConfig()).get_json(key))


def test_reassembly_is_capped_just_above_the_protocol_maximum() -> None:
    assert MAX_MESSAGE_BYTES < TRANSPORT_MAX_BYTES <= 2 * MAX_MESSAGE_BYTES
    assert _get("transport/link/rx/max_message_size") == TRANSPORT_MAX_BYTES


def test_a_whole_protocol_message_fits_one_batch_and_the_buffers_match_it() -> None:
    assert _get("transport/link/tx/batch_size") == BATCH_BYTES
    assert _get("transport/link/rx/buffer_size") == BATCH_BYTES
    assert BATCH_BYTES >= TRANSPORT_MAX_BYTES


def test_shared_memory_is_off_so_same_host_samples_go_through_reassembly() -> None:
    assert _get("transport/shared_memory/enabled") is False
