"""Protocol 2.0 helpers: CRC, stuffing, stream parsing and units, checked against the SDK."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from hal.drivers import dynamixel_protocol as dx


def test_ping_packet_matches_the_manual_example():
    # ROBOTIS e-manual, Protocol 2.0 ping example for id 1.
    assert dx.build_packet(1, dx.PING).hex(" ") == "ff ff fd 00 01 03 00 01 19 4e"


@given(st.binary(max_size=64))
def test_crc_equals_the_sdk_crc(data):
    from dynamixel_sdk import PacketHandler

    assert dx.crc16(data) == PacketHandler(2.0).updateCRC(0, list(data), len(data))


@given(st.binary(max_size=64))
def test_unstuff_inverts_stuff(body):
    assert dx.unstuff(dx.stuff(body)) == body


def test_stuffing_escapes_a_header_inside_the_params():
    assert dx.stuff(b"\xff\xff\xfd") == b"\xff\xff\xfd\xfd"


@given(st.integers(0, 252), st.integers(0, 255), st.binary(max_size=40), st.integers(1, 7))
def test_parser_recovers_packets_split_anywhere(dxl_id, inst, params, cut):
    packet = dx.build_packet(dxl_id, inst, params)
    parser = dx.PacketParser()
    stream = b"\x00\x13" + packet + packet
    got = []
    for i in range(0, len(stream), cut):
        got += parser.feed(stream[i : i + cut])
    assert got == [dx.Packet(dxl_id, inst, params)] * 2


def test_parser_drops_a_packet_with_a_bad_crc_and_counts_it():
    bad = bytearray(dx.build_status(3, 0, b"\x01\x02"))
    bad[-1] ^= 0xFF
    parser = dx.PacketParser()
    assert parser.feed(bytes(bad) + dx.build_status(4, 0)) == [dx.Packet(4, dx.STATUS, b"\x00")]
    assert parser.crc_errors == 1


def test_center_tick_is_zero_rad_and_a_turn_is_4096_ticks():
    assert dx.ticks_to_rad(2048) == 0.0
    assert dx.ticks_to_rad(2048 + 4096) == math.tau
    assert dx.rad_to_ticks(math.pi / 2) == 3072


@given(st.floats(-3.0, 3.0))
def test_position_round_trips_within_half_a_tick(rad):
    assert abs(dx.ticks_to_rad(dx.rad_to_ticks(rad)) - rad) <= math.pi / 4096 + 1e-12


def test_negative_register_values_are_signed():
    assert dx.signed32(0xFFFFFFFF) == -1


def test_hardware_error_bits_are_named():
    assert dx.describe_hardware_error(1 << 5 | 1 << 2) == "overheating, overload"
    assert dx.describe_status_error(0x80 | 3) == "CRC error, hardware error alert"
