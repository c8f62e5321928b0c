import contextlib
import math
import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from motor_models.catalog import default_catalog
from motor_models.errors import ProtocolError
from motor_models.protocols.mit import (
    MitCodec,
    MitCommand,
    MitErrorCode,
    MitReply,
    MitSpecial,
    parse_special,
)
from motor_models.protocols.quantize import Quantizer
from motor_models.spec import MitProtocol


def _codec(name: str) -> MitCodec:
    protocol = default_catalog()[name].protocol
    assert isinstance(protocol, MitProtocol)
    return MitCodec(protocol)


AK80 = _codec("AK80-9")
MIT_MOTORS = [
    name for name, spec in default_catalog().items() if isinstance(spec.protocol, MitProtocol)
]


def within_one_step(actual: float, expected: float, quantizer: Quantizer) -> bool:
    """One code, plus the float32 rounding the firmware's arithmetic adds (a few ulps)."""
    ulps = 4 * float(np.finfo(np.float32).eps) * max(abs(quantizer.x_min), abs(quantizer.x_max))
    return abs(actual - expected) <= quantizer.step + ulps


KATZ = MitCodec(AK80.ranges.model_copy(update={"reply_format": "katz6"}))


def test_known_vector_all_zero_command() -> None:
    assert AK80.encode_command(MitCommand()) == bytes.fromhex("7FFF7FF0000007FF")


def test_zero_torque_decodes_to_minus_4_4_mnm() -> None:
    decoded = AK80.decode_command(bytes.fromhex("7FFF7FF0000007FF"))
    assert decoded.torque_nm == pytest.approx(-4.396e-3, abs=1e-6)
    assert abs(decoded.torque_nm) < AK80.torque.step


def test_resolution_matches_the_reference() -> None:
    assert AK80.position.step == pytest.approx(0.38e-3, rel=0.01)
    assert AK80.velocity.step == pytest.approx(24.4e-3, rel=0.01)
    assert AK80.torque.step == pytest.approx(8.8e-3, rel=0.01)


def test_quantizer_truncates_and_clamps_like_the_firmware() -> None:
    q = Quantizer(-12.5, 12.5, 16)
    assert q.encode(0.0) == 32767  # 32767.5 truncated
    assert q.encode(-100.0) == 0
    assert q.encode(100.0) == 65535
    assert q.encode(float("nan")) == 0  # fmaxf(x_min, NaN) = x_min
    assert q.decode(65535) == 12.5
    assert q.decode(0) == -12.5


def test_bit_layout_of_each_field() -> None:
    data = AK80.encode_command(
        MitCommand(
            position_rad=12.5,
            velocity_rad_s=-50,
            kp_nm_per_rad=500,
            kd_nm_s_per_rad=0,
            torque_nm=18,
        )
    )
    assert data == bytes.fromhex("FFFF000FFF000FFF")


@pytest.mark.parametrize("name", MIT_MOTORS)
@given(
    p=st.floats(-1.0, 1.0),
    v=st.floats(-1.0, 1.0),
    kp=st.floats(0.0, 1.0),
    kd=st.floats(0.0, 1.0),
    t=st.floats(-1.0, 1.0),
)
def test_command_round_trip_within_one_step(
    name: str, p: float, v: float, kp: float, kd: float, t: float
) -> None:
    codec = _codec(name)
    r = codec.ranges
    command = MitCommand(
        p * r.position_max_rad,
        v * r.velocity_max_rad_s,
        kp * r.kp_max_nm_per_rad,
        kd * r.kd_max_nm_s_per_rad,
        t * r.torque_max_nm,
    )
    back = codec.decode_command(codec.encode_command(command))
    assert within_one_step(back.position_rad, command.position_rad, codec.position)
    assert within_one_step(back.velocity_rad_s, command.velocity_rad_s, codec.velocity)
    assert within_one_step(back.kp_nm_per_rad, command.kp_nm_per_rad, codec.kp)
    assert within_one_step(back.kd_nm_s_per_rad, command.kd_nm_s_per_rad, codec.kd)
    assert within_one_step(back.torque_nm, command.torque_nm, codec.torque)


@given(
    driver_id=st.integers(0, 255),
    p=st.floats(-12.5, 12.5),
    v=st.floats(-50, 50),
    t=st.floats(-18, 18),
    temp=st.integers(0, 255),
    err=st.sampled_from(list(MitErrorCode)),
)
def test_reply_round_trip_both_formats(
    driver_id: int, p: float, v: float, t: float, temp: int, err: MitErrorCode
) -> None:
    reply = MitReply(driver_id, p, v, t, float(temp), err)
    back = AK80.decode_reply(AK80.encode_reply(reply))
    assert (back.driver_id, back.temperature_c, back.error_code) == (driver_id, temp, err)
    assert within_one_step(back.position_rad, p, AK80.position)
    assert within_one_step(back.velocity_rad_s, v, AK80.velocity)
    assert within_one_step(back.torque_nm, t, AK80.torque)
    short = KATZ.encode_reply(reply)
    assert len(short) == 6
    katz = KATZ.decode_reply(short)
    assert katz.temperature_c is None and katz.error_code is None
    assert katz.torque_nm == back.torque_nm


@given(st.binary(min_size=8, max_size=8))
def test_any_eight_bytes_decode_to_in_range_values(data: bytes) -> None:
    command = AK80.decode_command(data)
    assert -12.5 <= command.position_rad <= 12.5
    assert 0.0 <= command.kp_nm_per_rad <= 500.0
    assert -18.0 <= command.torque_nm <= 18.0


@given(st.binary(max_size=16))
def test_decoding_arbitrary_bytes_never_raises_anything_but_protocol_error(data: bytes) -> None:
    for decode in (AK80.decode_command, AK80.decode_reply, KATZ.decode_reply):
        with contextlib.suppress(ProtocolError):
            decode(data)
    parse_special(data)


def test_wrong_lengths_and_codes_are_named() -> None:
    with pytest.raises(ProtocolError, match="must be 8 bytes, got 7"):
        AK80.decode_command(bytes(7))
    with pytest.raises(ProtocolError, match="error code 9 is not a known code"):
        AK80.decode_reply(bytes(7) + b"\x09")


def test_special_frames() -> None:
    assert MitSpecial.ENTER_MOTOR_MODE.frame_data == bytes.fromhex("FFFFFFFFFFFFFFFC")
    assert parse_special(bytes.fromhex("FFFFFFFFFFFFFFFD")) is MitSpecial.EXIT_MOTOR_MODE
    assert parse_special(bytes.fromhex("FFFFFFFFFFFFFFFE")) is MitSpecial.SET_ZERO
    assert parse_special(bytes.fromhex("FFFFFFFFFFFFFFFF")) is None
    assert parse_special(bytes.fromhex("FFFFFFFFFFFFFC")) is None


_FLOAT32 = struct.Struct("<f")


def _f32(x: float) -> float:
    """Round a double to the nearest float32, as a C float assignment does."""
    value: float = _FLOAT32.unpack(_FLOAT32.pack(x))[0]
    return value


def _reference_encode(x: float, lo: float, hi: float, bits: int) -> int:
    """An independent float32 reference: each C float operation done in double and rounded to
    float32 (exact for +, −, ×, ÷: a double holds more than 2·24 + 2 bits)."""
    lo32, hi32, codes = _f32(lo), _f32(hi), (1 << bits) - 1
    clamped = _f32(min(max(x, lo32), hi32))
    return int(_f32(_f32(_f32(clamped - lo32) * codes) / _f32(hi32 - lo32)))


def _reference_decode(code: int, lo: float, hi: float, bits: int) -> float:
    lo32, span = _f32(lo), _f32(_f32(hi) - _f32(lo))
    return _f32(_f32(_f32(code * span) / ((1 << bits) - 1)) + lo32)


@pytest.mark.parametrize(
    ("lo", "hi", "bits"),
    [(-12.5, 12.5, 16), (-12.57, 12.57, 16), (-50.0, 50.0, 12), (0.0, 5.0, 12), (-18, 18, 12)],
)
def test_quantizer_matches_a_float32_reference(lo: float, hi: float, bits: int) -> None:
    q = Quantizer(lo, hi, bits)
    for code in range(0, 1 << bits, 7):
        assert q.decode(code) == _reference_decode(code, lo, hi, bits)
    rng = np.random.default_rng(bits)
    boundaries = [q.decode(c) for c in range(0, 1 << bits, 97)]  # where truncation flips
    samples = np.concatenate(
        [
            rng.uniform(lo * 1.1, hi * 1.1, 5000),
            boundaries,
            [math.nextafter(x, -math.inf) for x in boundaries],
            [math.nextafter(x, math.inf) for x in boundaries],
        ]
    )
    for x in samples:
        assert q.encode(float(x)) == _reference_encode(float(x), lo, hi, bits)


@pytest.mark.parametrize(
    ("lo", "hi", "bits"), [(-12.5, 12.5, 16), (-50.0, 50.0, 12), (0.0, 5.0, 12)]
)
def test_every_code_and_every_truncation_boundary_matches_the_reference(
    lo: float, hi: float, bits: int
) -> None:
    """The tables hold each code's value, and the least double of each code: that double
    encodes to the code, the double just below it to the code below (every boundary)."""
    q = Quantizer(lo, hi, bits)
    for code in range(q.max_code + 1):
        assert q.decode(code) == _reference_decode(code, lo, hi, bits), code
    for code, least in enumerate(q._thresholds, start=1):
        assert _reference_encode(least, lo, hi, bits) == code
        assert _reference_encode(math.nextafter(least, -math.inf), lo, hi, bits) == code - 1
    for x in (-math.inf, -1e30, lo, -0.0, 0.0, 1e-40, hi, 1e30, math.inf):
        assert q.encode(x) == _reference_encode(x, lo, hi, bits), x
    assert q.encode(math.nan) == 0  # fmaxf(NaN, x_min) is x_min
