"""MIT-mode actuator protocol (Mini Cheetah, CubeMars AK series): pure packing and unpacking.

Command frame (8 bytes, big-endian bit fields)::

    position 16 bit | velocity 12 bit | kp 12 bit | kd 12 bit | feed-forward torque 12 bit

Reply frame (6 bytes; some firmwares append temperature and an error byte)::

    motor id 8 bit | position 16 bit | velocity 12 bit | current (torque) 12 bit

Every field maps linearly from ``[min, max]`` of the motor model onto ``[0, 2**bits - 1]``.
"""

from __future__ import annotations

from dataclasses import dataclass

ENTER_MOTOR_MODE = bytes([0xFF] * 7 + [0xFC])
EXIT_MOTOR_MODE = bytes([0xFF] * 7 + [0xFD])
ZERO_POSITION = bytes([0xFF] * 7 + [0xFE])
SPECIAL_FRAMES = (ENTER_MOTOR_MODE, EXIT_MOTOR_MODE, ZERO_POSITION)

REPLY_LENGTH = 6


@dataclass(frozen=True)
class MotorModel:
    """Value ranges of one actuator model's MIT-mode fields (rad, rad/s, N·m/rad, N·m·s/rad, N·m)."""

    name: str
    p_max: float
    v_max: float
    t_max: float
    kp_max: float = 500.0
    kd_max: float = 5.0


# Ranges are firmware constants: they must match what the motor was flashed with, or every value
# decodes scaled. Sources: Ben Katz's Mini Cheetah motor controller firmware (math_ops/user_config)
# and the CubeMars AK tables as used by the dfki-ric "mini-cheetah-tmotor-python-can" library.
# AK80-6 V2 appears there with both 38.2 and 76 rad/s: newer V2 firmwares use 76 (checked against
# the CubeMars manual's MIT table); flash or configure accordingly.
MOTOR_MODELS: dict[str, MotorModel] = {
    m.name: m
    for m in (
        MotorModel("mini_cheetah", p_max=12.5, v_max=65.0, t_max=18.0),
        MotorModel("AK80-6_V1.1", p_max=12.5, v_max=22.5, t_max=12.0),
        MotorModel("AK80-6_V2", p_max=12.5, v_max=76.0, t_max=12.0),
        MotorModel("AK80-9_V2", p_max=12.5, v_max=25.64, t_max=18.0),
        MotorModel("AK10-9_V1.1", p_max=12.5, v_max=50.0, t_max=65.0),
        MotorModel("AK70-10", p_max=12.5, v_max=50.0, t_max=25.0),
    )
}


@dataclass(frozen=True)
class MitCommand:
    """One MIT-mode set point: position (rad), velocity (rad/s), gains and feed-forward torque."""

    position: float
    velocity: float = 0.0
    kp: float = 0.0
    kd: float = 0.0
    torque: float = 0.0


@dataclass(frozen=True)
class MitReply:
    """A decoded reply: motor id, position (rad), velocity (rad/s), torque (N·m)."""

    motor_id: int
    position: float
    velocity: float
    torque: float


def float_to_uint(x: float, lo: float, hi: float, bits: int) -> int:
    """Map ``x`` (clipped to [lo, hi]) onto an unsigned ``bits``-bit integer."""
    x = min(max(x, lo), hi)
    return int((x - lo) * ((1 << bits) - 1) / (hi - lo))


def uint_to_float(u: int, lo: float, hi: float, bits: int) -> float:
    """Inverse of :func:`float_to_uint` (to within one quantisation step)."""
    return u * (hi - lo) / ((1 << bits) - 1) + lo


def pack_command(cmd: MitCommand, model: MotorModel) -> bytes:
    """Pack a set point into the 8-byte MIT command frame; out-of-range values saturate."""
    p = float_to_uint(cmd.position, -model.p_max, model.p_max, 16)
    v = float_to_uint(cmd.velocity, -model.v_max, model.v_max, 12)
    kp = float_to_uint(cmd.kp, 0.0, model.kp_max, 12)
    kd = float_to_uint(cmd.kd, 0.0, model.kd_max, 12)
    t = float_to_uint(cmd.torque, -model.t_max, model.t_max, 12)
    return bytes(
        (
            p >> 8,
            p & 0xFF,
            v >> 4,
            ((v & 0xF) << 4) | (kp >> 8),
            kp & 0xFF,
            kd >> 4,
            ((kd & 0xF) << 4) | (t >> 8),
            t & 0xFF,
        )
    )


def unpack_command(data: bytes, model: MotorModel) -> MitCommand:
    """Decode an 8-byte command frame (the motor side; used by the emulator and tests)."""
    if len(data) != 8:
        raise ValueError(f"MIT command frame must be 8 bytes, got {len(data)}")
    p = (data[0] << 8) | data[1]
    v = (data[2] << 4) | (data[3] >> 4)
    kp = ((data[3] & 0xF) << 8) | data[4]
    kd = (data[5] << 4) | (data[6] >> 4)
    t = ((data[6] & 0xF) << 8) | data[7]
    return MitCommand(
        position=uint_to_float(p, -model.p_max, model.p_max, 16),
        velocity=uint_to_float(v, -model.v_max, model.v_max, 12),
        kp=uint_to_float(kp, 0.0, model.kp_max, 12),
        kd=uint_to_float(kd, 0.0, model.kd_max, 12),
        torque=uint_to_float(t, -model.t_max, model.t_max, 12),
    )


def pack_reply(reply: MitReply, model: MotorModel) -> bytes:
    """Pack a motor's state into the 6-byte reply frame (the motor side)."""
    p = float_to_uint(reply.position, -model.p_max, model.p_max, 16)
    v = float_to_uint(reply.velocity, -model.v_max, model.v_max, 12)
    t = float_to_uint(reply.torque, -model.t_max, model.t_max, 12)
    return bytes(
        (reply.motor_id & 0xFF, p >> 8, p & 0xFF, v >> 4, ((v & 0xF) << 4) | (t >> 8), t & 0xFF)
    )


def reply_id(data: bytes) -> int | None:
    """The motor id a reply claims to come from, or None if the frame is too short to be one."""
    return data[0] if len(data) >= REPLY_LENGTH else None


def unpack_reply(data: bytes, model: MotorModel) -> MitReply:
    """Decode a reply frame; raises ValueError for a frame shorter than 6 bytes."""
    if len(data) < REPLY_LENGTH:
        raise ValueError(f"MIT reply must be at least {REPLY_LENGTH} bytes, got {len(data)}")
    p = (data[1] << 8) | data[2]
    v = (data[3] << 4) | (data[4] >> 4)
    t = ((data[4] & 0xF) << 8) | data[5]
    return MitReply(
        motor_id=data[0],
        position=uint_to_float(p, -model.p_max, model.p_max, 16),
        velocity=uint_to_float(v, -model.v_max, model.v_max, 12),
        torque=uint_to_float(t, -model.t_max, model.t_max, 12),
    )


def frame_bits_worst_case(data_bytes: int, extended_id: bool = False) -> int:
    """Bits on the wire of one classic CAN data frame with worst-case bit stuffing.

    Stuffable part (SOF..CRC) is 34 + 8n bits for an 11-bit id (54 + 8n extended); a stuff bit
    can follow every 4 bits after the first 5, so at most floor((s - 1) / 4) extra. The CRC
    delimiter, ACK (2), EOF (7) and intermission (3) add 13 unstuffed bits.
    """
    stuffable = (54 if extended_id else 34) + 8 * data_bytes
    return stuffable + (stuffable - 1) // 4 + 13


def bus_load(frames_per_second: dict[int, float], bitrate: float) -> float:
    """Fraction of ``bitrate`` used by frames given as {data bytes: frames per second}."""
    bits = sum(frame_bits_worst_case(n) * rate for n, rate in frames_per_second.items())
    return bits / bitrate
