import contextlib
import math
import struct

import can
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from motor_models.errors import ProtocolError
from motor_models.frames import CanFrame
from motor_models.protocols import sensors as sf
from motor_models.protocols.sensors import (
    ContactSample,
    ImuAssembler,
    ImuOrientation,
    ImuRate,
    ImuSample,
)

Q_STEP = 2.0**-15
RATE_STEP = 2.0**-9
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
ZERO3 = np.zeros(3)

unit_quaternions = (
    st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4)
    .filter(lambda q: math.hypot(*q) > 0.1)
    .map(lambda q: np.array(q) / math.hypot(*q))
)
rates_rad_s = st.lists(st.floats(-70.0, 70.0), min_size=3, max_size=3).map(np.array)
sequences = st.integers(0, 255)


def _code(x: float, step: float) -> int:
    """The documented quantization: saturate to int16, round to nearest, ties to even."""
    return round(min(max(x / step, -32768.0), 32767.0))


def _documented_bytes(sample: ImuSample) -> tuple[bytes, bytes]:
    q = [_code(c, Q_STEP) for c in sample.orientation_wxyz]
    w = [_code(c, RATE_STEP) for c in sample.angular_velocity_rad_s]
    status = 1 if sample.orientation_valid else 0
    return struct.pack("<4h", *q), struct.pack("<3hBB", *w, sample.sequence, status)


def _decode_imu(sample: ImuSample) -> tuple[ImuOrientation, ImuRate]:
    orientation_frame, rate_frame = sf.encode_imu(sample)
    orientation = sf.decode_sensor(orientation_frame, 2)
    rate = sf.decode_sensor(rate_frame, 2)
    assert isinstance(orientation, ImuOrientation) and isinstance(rate, ImuRate)
    return orientation, rate


# --- the DBC --------------------------------------------------------------------------------


def test_dbc_loads_and_matches_the_constants() -> None:
    db = sf.database()
    assert {m.frame_id for m in db.messages} == sf.SENSOR_FRAME_IDS
    assert len(sf.SENSOR_FRAME_IDS) == 3
    for message in db.messages:
        assert not message.is_extended_frame and not message.is_fd
        assert message.name == sf.FRAME_NAMES[message.frame_id]
        assert message.length == sf.FRAME_LENGTHS[message.frame_id]
        assert message.comment
        assert all(s.byte_order == "little_endian" for s in message.signals)
    orientation = db.get_message_by_name("IMU_Orientation")
    assert [s.name for s in orientation.signals] == ["Quat_W", "Quat_X", "Quat_Y", "Quat_Z"]
    assert all(
        (s.length, s.is_signed, s.scale) == (16, True, sf.QUATERNION_SCALE)
        for s in orientation.signals
    )
    rate = db.get_message_by_name("IMU_Rate")
    gyro = [s for s in rate.signals if s.name.startswith("Gyro_")]
    assert all(
        (s.length, s.is_signed, s.scale, s.unit) == (16, True, sf.RATE_SCALE_RAD_S, "rad/s")
        for s in gyro
    )
    assert (rate.get_signal_by_name("Sequence").start, rate.length) == (48, 8)
    assert rate.get_signal_by_name("Orientation_Valid").start == 56
    contact = db.get_message_by_name("Foot_Contact")
    assert [contact.get_signal_by_name(f"Contact_{i}").start for i in range(8)] == list(range(8))
    assert contact.get_signal_by_name("Sequence").start == 8


def test_known_bytes() -> None:
    sample = ImuSample(IDENTITY, np.array([1.0, -1.0, 0.5]), sequence=0x2A)
    orientation, rate = sf.encode_imu(sample)
    assert (orientation.arbitration_id, rate.arbitration_id) == (0x0A1, 0x0A2)
    assert str(orientation) == "0A1#FF7F000000000000"  # +1.0 saturates to 32767
    assert str(rate) == "0A2#000200FE00012A01"
    frame = sf.encode_contact(ContactSample((True, False, True), sequence=7))
    assert str(frame) == "0B0#0507"


@settings(max_examples=2000)
@given(q=unit_quaternions, w=rates_rad_s, sequence=sequences, valid=st.booleans())
def test_bytes_follow_the_documented_layout(
    q: np.ndarray, w: np.ndarray, sequence: int, valid: bool
) -> None:
    sample = ImuSample(q, w, sequence, valid)
    orientation, rate = sf.encode_imu(sample)
    assert (orientation.data, rate.data) == _documented_bytes(sample)


def _saturated(message: str, names: tuple[str, ...], values: np.ndarray) -> dict[str, float]:
    """Each value clamped to its signal's range in the DBC."""
    signals = [sf.database().get_message_by_name(message).get_signal_by_name(n) for n in names]
    return {
        s.name: min(max(float(v), s.minimum), s.maximum)
        for s, v in zip(signals, values, strict=True)
    }


def _dbc_frames(sample: ImuSample, contact: ContactSample) -> list[bytes]:
    """The three frames as cantools encodes them from the DBC (the layout's definition), each
    value saturated to its signal's range first."""
    db = sf.database()
    quaternion = ("Quat_W", "Quat_X", "Quat_Y", "Quat_Z")
    q = _saturated("IMU_Orientation", quaternion, sample.orientation_wxyz)
    w = _saturated("IMU_Rate", ("Gyro_X", "Gyro_Y", "Gyro_Z"), sample.angular_velocity_rad_s)
    bits = {f"Contact_{i}": int(i < len(contact.contact) and contact.contact[i]) for i in range(8)}
    rate = {**w, "Sequence": sample.sequence, "Orientation_Valid": int(sample.orientation_valid)}
    return [
        bytes(db.get_message_by_name("IMU_Orientation").encode(q, strict=False)),
        bytes(
            db.get_message_by_name("IMU_Rate").encode({**rate, "Status_Reserved": 0}, strict=False)
        ),
        bytes(
            db.get_message_by_name("Foot_Contact").encode({**bits, "Sequence": contact.sequence})
        ),
    ]


@settings(max_examples=1000)
@given(
    q=unit_quaternions,
    w=st.lists(st.floats(-63.99, 63.99), min_size=3, max_size=3).map(np.array),
    sequence=sequences,
    valid=st.booleans(),
    mask=st.lists(st.booleans(), min_size=0, max_size=8),
)
def test_frames_are_the_dbcs_both_ways(
    q: np.ndarray, w: np.ndarray, sequence: int, valid: bool, mask: list[bool]
) -> None:
    """Encoding gives the bytes cantools gives from the DBC, and decoding reads cantools'
    values back (before the quaternion's renormalization)."""
    sample, contact = ImuSample(q, w, sequence, valid), ContactSample(tuple(mask), sequence)
    frames = [*sf.encode_imu(sample), sf.encode_contact(contact)]
    expected = _dbc_frames(sample, contact)
    assert [f.data for f in frames] == expected
    db = sf.database()
    orientation, rate = (sf.decode_sensor(f, 2) for f in frames[:2])
    assert isinstance(orientation, ImuOrientation) and isinstance(rate, ImuRate)
    dbc_q = db.get_message_by_name("IMU_Orientation").decode(expected[0])
    raw_q = np.array([dbc_q[n] for n in ("Quat_W", "Quat_X", "Quat_Y", "Quat_Z")])
    assert np.array_equal(orientation.orientation_wxyz, raw_q / np.linalg.norm(raw_q))
    dbc_rate = db.get_message_by_name("IMU_Rate").decode(expected[1])
    assert rate.angular_velocity_rad_s.tolist() == [dbc_rate[f"Gyro_{a}"] for a in "XYZ"]
    assert (rate.sequence, rate.orientation_valid) == (sequence, valid)
    decoded = sf.decode_sensor(frames[2], 8)
    assert isinstance(decoded, ContactSample)
    assert decoded.contact == tuple(mask) + (False,) * (8 - len(mask))


@pytest.mark.parametrize("k", [-3, -2, 0, 1, 2, 1000, 32766])
def test_ties_round_to_even_like_cantools(k: int) -> None:
    w = np.full(3, (k + 0.5) * RATE_STEP)
    _, rate = sf.encode_imu(ImuSample(IDENTITY, w, 0))
    expected = k if k % 2 == 0 else k + 1
    assert struct.unpack("<3h", rate.data[:6]) == (expected,) * 3


# --- round trips ----------------------------------------------------------------------------


@given(q=unit_quaternions, w=st.lists(st.floats(-64.0, 63.99), min_size=3, max_size=3))
def test_round_trip_within_quantization(q: np.ndarray, w: list[float]) -> None:
    sample = ImuSample(q, np.array(w), 9)
    orientation_frame, _ = sf.encode_imu(sample)
    raw = np.array(struct.unpack("<4h", orientation_frame.data)) * Q_STEP
    assert np.max(np.abs(raw - q)) <= Q_STEP  # before renormalization
    orientation, rate = _decode_imu(sample)
    assert abs(np.linalg.norm(orientation.orientation_wxyz) - 1.0) < 1e-15
    assert np.max(np.abs(orientation.orientation_wxyz - q)) <= 3 * Q_STEP
    assert np.max(np.abs(rate.angular_velocity_rad_s - w)) <= RATE_STEP / 2
    assert (rate.sequence, rate.orientation_valid) == (9, True)


def test_renormalization_removes_the_quantization_norm_error() -> None:
    q = np.array([0.9, 0.3, -0.3, 0.1]) / math.hypot(0.9, 0.3, -0.3, 0.1)
    for quaternion in (IDENTITY, q):
        frame, _ = sf.encode_imu(ImuSample(quaternion, ZERO3, 0))
        raw = np.array(struct.unpack("<4h", frame.data)) * Q_STEP
        assert 1e-6 < abs(np.linalg.norm(raw) - 1.0) <= Q_STEP
        decoded = sf.decode_sensor(frame, 0)
        assert isinstance(decoded, ImuOrientation)
        assert np.linalg.norm(decoded.orientation_wxyz) == pytest.approx(1.0, abs=1e-15)


@given(mask=st.integers(0, 255), sequence=sequences)
def test_contact_round_trip(mask: int, sequence: int) -> None:
    contact = tuple(bool(mask >> i & 1) for i in range(8))
    decoded = sf.decode_sensor(sf.encode_contact(ContactSample(contact, sequence)), 8)
    assert decoded == ContactSample(contact, sequence)


def test_contact_with_fewer_points_than_bits() -> None:
    frame = sf.encode_contact(ContactSample((False, True), 3))
    assert frame.data == b"\x02\x03"
    assert sf.decode_sensor(frame, 2) == ContactSample((False, True), 3)
    assert sf.decode_sensor(frame, 4) == ContactSample((False, True, False, False), 3)


def test_invalid_orientation_flag_round_trips() -> None:
    _, rate = _decode_imu(ImuSample(IDENTITY, ZERO3, 0, orientation_valid=False))
    assert rate.orientation_valid is False


def test_python_can_messages_decode() -> None:
    frame = sf.encode_contact(ContactSample((True,), 200))
    message = can.Message(
        arbitration_id=frame.arbitration_id, data=frame.data, is_extended_id=False
    )
    assert sf.decode_sensor(message, 1) == ContactSample((True,), 200)


def test_decoded_arrays_are_read_only() -> None:
    orientation, rate = _decode_imu(ImuSample(IDENTITY, ZERO3, 0))
    sample = ImuSample(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), 0)
    for array in (
        orientation.orientation_wxyz,
        rate.angular_velocity_rad_s,
        sample.orientation_wxyz,
    ):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 2.0


# --- saturation and invalid samples ---------------------------------------------------------


@pytest.mark.parametrize(
    ("omega_rad_s", "code"),
    [(64.0, 32767), (100.0, 32767), (1e300, 32767), (-64.0, -32768), (-1e300, -32768)],
)
def test_rates_saturate(omega_rad_s: float, code: int) -> None:
    _, rate = sf.encode_imu(ImuSample(IDENTITY, np.full(3, omega_rad_s), 0))
    assert struct.unpack("<3h", rate.data[:6]) == (code,) * 3
    decoded = sf.decode_sensor(rate, 0)
    assert isinstance(decoded, ImuRate)
    assert np.all(decoded.angular_velocity_rad_s == code * RATE_STEP)


def test_quaternion_saturates_at_plus_one_only() -> None:
    frame, _ = sf.encode_imu(ImuSample(-IDENTITY, ZERO3, 0))
    assert struct.unpack("<4h", frame.data) == (-32768, 0, 0, 0)
    frame, _ = sf.encode_imu(ImuSample(np.array([1.005, 0.0, 0.0, 0.0]), ZERO3, 0))
    assert struct.unpack("<4h", frame.data) == (32767, 0, 0, 0)


def test_encoding_is_pure() -> None:
    sample = ImuSample(IDENTITY, np.full(3, 1e3), 0)
    assert sf.encode_imu(sample) == sf.encode_imu(sample)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("index", [0, 3])
def test_non_finite_orientation_is_named(bad: float, index: int) -> None:
    q = IDENTITY.copy()
    q[index] = bad
    with pytest.raises(ProtocolError, match=rf"orientation_wxyz\[{index}\] is not finite"):
        sf.encode_imu(ImuSample(q, ZERO3, 0))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_rate_is_named(bad: float) -> None:
    with pytest.raises(ProtocolError, match=r"angular_velocity_rad_s\[2\] is not finite"):
        sf.encode_imu(ImuSample(IDENTITY, np.array([0.0, 0.0, bad]), 0))


@pytest.mark.parametrize("q", [[0.0, 0.0, 0.0, 0.0], [2.0, 0.0, 0.0, 0.0], [0.5, 0.5, 0.5, 0.0]])
def test_non_unit_quaternion_is_refused(q: list[float]) -> None:
    with pytest.raises(ProtocolError, match=r"orientation_wxyz has norm .* not a unit"):
        sf.encode_imu(ImuSample(np.array(q), ZERO3, 0))


@pytest.mark.parametrize("sequence", [-1, 256])
def test_sequence_outside_a_byte_is_refused(sequence: int) -> None:
    with pytest.raises(ProtocolError, match=rf"ImuSample.sequence {sequence} outside 0\.\.255"):
        sf.encode_imu(ImuSample(IDENTITY, ZERO3, sequence))
    with pytest.raises(ProtocolError, match=rf"ContactSample.sequence {sequence} outside"):
        sf.encode_contact(ContactSample((True,), sequence))


def test_too_many_contact_points_is_refused() -> None:
    with pytest.raises(ProtocolError, match="has 9 points; Foot_Contact carries at most 8"):
        sf.encode_contact(ContactSample((False,) * 9, 0))


def test_sample_shapes_are_checked() -> None:
    with pytest.raises(ProtocolError, match=r"orientation_wxyz must have shape \(4,\)"):
        ImuSample(np.zeros(3), ZERO3, 0)
    with pytest.raises(ProtocolError, match=r"angular_velocity_rad_s must have shape \(3,\)"):
        ImuSample(IDENTITY, np.zeros((3, 1)), 0)


# --- malformed frames -----------------------------------------------------------------------

_GOOD_ORIENTATION = struct.pack("<4h", 32767, 0, 0, 0)


@pytest.mark.parametrize(
    ("frame", "reason"),
    [
        (CanFrame(0x0A1, _GOOD_ORIENTATION[:7]), "IMU_Orientation must carry 8 bytes, got 7"),
        (CanFrame(0x0A2, bytes(9), is_fd=True), "CAN-FD"),
        (CanFrame(0x0A2, bytes(6)), "IMU_Rate must carry 8 bytes, got 6"),
        (CanFrame(0x0B0, bytes(1)), "Foot_Contact must carry 2 bytes, got 1"),
        (CanFrame(0x0B0, bytes(3)), "Foot_Contact must carry 2 bytes, got 3"),
        (CanFrame(0x0A1, _GOOD_ORIENTATION, is_extended_id=True), "extended id"),
        (CanFrame(0x0A1, _GOOD_ORIENTATION, is_fd=True), "CAN-FD"),
        (CanFrame(0x0A1, b"", is_remote_frame=True, dlc=8), "remote frame for IMU_Orientation"),
        (CanFrame(0x0B0, b"", is_remote_frame=True, dlc=2), "remote frame for Foot_Contact"),
        (CanFrame(0x0A3, bytes(8)), "id 0x0A3 is not a sensor frame"),
        (CanFrame(0x000, bytes(8)), "id 0x000 is not a sensor frame"),
        (CanFrame(0x0A1, bytes(8)), "IMU_Orientation quaternion has norm 0"),
        (CanFrame(0x0A1, struct.pack("<4h", 16384, 0, 0, 0)), "norm 0.5, not a unit"),
        (CanFrame(0x0A2, bytes(7) + b"\x03"), "status 0x03 sets reserved bits"),
        (CanFrame(0x0A2, bytes(7) + b"\x80"), "status 0x80 sets reserved bits"),
        (CanFrame(0x0B0, b"\x10\x00"), "mask 0x10 sets bits at or beyond n_contacts=4"),
        (CanFrame(0x0B0, b"\x80\x00"), "mask 0x80 sets bits at or beyond n_contacts=4"),
    ],
)
def test_malformed_frames_are_named(frame: CanFrame, reason: str) -> None:
    with pytest.raises(ProtocolError, match=reason):
        sf.decode_sensor(frame, 4)


@pytest.mark.parametrize("n_contacts", [-1, 9])
def test_n_contacts_range(n_contacts: int) -> None:
    frame = sf.encode_contact(ContactSample((), 0))
    with pytest.raises(ProtocolError, match=rf"n_contacts {n_contacts} outside 0\.\.8"):
        sf.decode_sensor(frame, n_contacts)


@given(
    ident=st.sampled_from([*sorted(sf.SENSOR_FRAME_IDS), 0x0A0, 0x7FF]),
    data=st.binary(max_size=8),
    extended=st.booleans(),
    remote=st.booleans(),
    fd=st.booleans(),
    n_contacts=st.integers(0, 8),
)
def test_decode_never_raises_anything_but_protocol_error(
    ident: int, data: bytes, extended: bool, remote: bool, fd: bool, n_contacts: int
) -> None:
    with contextlib.suppress(ProtocolError):
        sf.decode_sensor(CanFrame(ident, data, extended, remote, fd), n_contacts)


# --- counters and pairing -------------------------------------------------------------------


def test_counter_rolls_over() -> None:
    assert [sf.next_sequence(s) for s in (0, 254, 255)] == [1, 255, 0]
    _, rate = _decode_imu(ImuSample(IDENTITY, ZERO3, 255))
    assert rate.sequence == 255
    contact = sf.decode_sensor(sf.encode_contact(ContactSample((True,), 255)), 1)
    assert isinstance(contact, ContactSample) and contact.sequence == 255
    assembler = ImuAssembler()
    sequence = 250
    for _ in range(12):
        orientation, rate = _decode_imu(ImuSample(IDENTITY, ZERO3, sequence))
        assert assembler.push(orientation) is None
        sample = assembler.push(rate)
        assert sample is not None and sample.sequence == sequence
        sequence = sf.next_sequence(sequence)
    assert sequence == 6
    assert (
        assembler.sequence_jumps,
        assembler.unpaired_orientations,
        assembler.unpaired_rates,
    ) == (0, 0, 0)


def test_assembler_pairs_orientation_with_the_following_rate() -> None:
    q = np.array([0.0, 1.0, 0.0, 0.0])
    orientation, rate = _decode_imu(ImuSample(q, np.array([0.5, 0.25, -1.0]), 17, False))
    assembler = ImuAssembler()
    assert assembler.push(orientation) is None
    sample = assembler.push(rate)
    assert sample is not None
    np.testing.assert_array_equal(sample.orientation_wxyz, [0.0, 1.0, 0.0, 0.0])
    np.testing.assert_array_equal(sample.angular_velocity_rad_s, [0.5, 0.25, -1.0])
    assert (sample.sequence, sample.orientation_valid) == (17, False)


def test_assembler_counts_lost_halves_and_jumps() -> None:
    assembler = ImuAssembler()
    o0, r0 = _decode_imu(ImuSample(IDENTITY, ZERO3, 0))
    o1, r1 = _decode_imu(ImuSample(IDENTITY, ZERO3, 1))
    _, r5 = _decode_imu(ImuSample(IDENTITY, ZERO3, 5))
    assert assembler.push(o0) is None
    assert assembler.push(o1) is None  # r0 lost: o0 is replaced
    assert assembler.push(r1) is not None
    assert assembler.push(r5) is None  # o5 lost: the rate alone is dropped
    assert assembler.push(r0) is None
    assert (assembler.unpaired_orientations, assembler.unpaired_rates) == (1, 2)
    assert assembler.sequence_jumps == 2  # 1 -> 5 and 5 -> 0
