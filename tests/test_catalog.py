from pathlib import Path

import pytest
import yaml

from motor_models.catalog import default_catalog, load_catalog
from motor_models.envelope import DirectionParams, EnvelopeParams
from motor_models.errors import ConfigError
from motor_models.spec import MitProtocol, load_motor_spec

REQUIRED = {"AK80-9", "AK10-9", "AK70-10", "CyberGear", "RABBIT-HD50"}


def test_catalog_holds_the_required_actuators_with_sources() -> None:
    catalog = default_catalog()
    assert set(catalog) >= REQUIRED
    for spec in catalog.values():
        assert spec.sources


def test_ak80_9_matches_its_datasheet_and_protocol_ranges() -> None:
    spec = default_catalog()["AK80-9"]
    assert spec.gear_ratio == 9.0
    assert spec.envelope.positive.peak_torque_nm == 18.0
    assert spec.envelope.continuous_torque_nm == 9.0
    assert isinstance(spec.protocol, MitProtocol)
    assert (spec.protocol.position_max_rad, spec.protocol.velocity_max_rad_s) == (12.5, 50.0)
    assert spec.protocol.torque_max_nm == 18.0


def test_rabbit_actuator_is_in_the_literature_band() -> None:
    spec = default_catalog()["RABBIT-HD50"]
    assert 75.0 <= spec.envelope.positive.peak_torque_nm <= 100.0
    assert spec.reflected_inertia_kg_m2 == pytest.approx(0.83, abs=1e-3)


@pytest.mark.parametrize("peak_nm", [70.0, 150.0])
def test_a_peak_torque_variant_is_the_same_motor_scaled(peak_nm: float) -> None:
    """A variant is a longer or shorter stack of the same motor: speeds kept, the continuous
    torque and the torque constant scaled with the peak, so the rated torque still settles the
    winding at the derating start and a given torque heats it 1/s² as much."""
    spec = default_catalog()["RABBIT-HD50"]
    variant = spec.with_peak_torque(peak_nm)
    scale = peak_nm / 90.0
    assert variant.name == f"RABBIT-HD50@{peak_nm:g}Nm"
    assert variant.envelope.positive.peak_torque_nm == peak_nm
    assert variant.envelope.negative_or_mirror.peak_torque_nm == peak_nm
    knee_and_no_load = ("knee_speed_rad_s", "no_load_speed_rad_s")
    for field in knee_and_no_load:
        assert getattr(variant.envelope.positive, field) == getattr(spec.envelope.positive, field)
    assert isinstance(variant.protocol, MitProtocol)
    assert variant.protocol.torque_max_nm == max(100.0, peak_nm)
    assert variant.gear_ratio == spec.gear_ratio
    assert variant.envelope.continuous_torque_nm == pytest.approx(40.0 * scale)
    assert spec.thermal is not None and variant.thermal is not None
    assert variant.thermal.torque_constant_nm_per_a == pytest.approx(4.0 * scale)
    rated = variant.thermal.steady_state_torque_nm(variant.thermal.derating_start_c)
    assert rated == pytest.approx(spec.thermal.steady_state_torque_nm(90.0) * scale)


def test_an_asymmetric_variant_keeps_its_braking_limit() -> None:
    asymmetric = default_catalog()["AK80-9"].model_copy(
        update={
            "envelope": EnvelopeParams(
                positive=DirectionParams(
                    peak_torque_nm=18.0, knee_speed_rad_s=10.0, no_load_speed_rad_s=40.0
                ),
                negative=DirectionParams(
                    peak_torque_nm=16.0,
                    knee_speed_rad_s=10.0,
                    no_load_speed_rad_s=40.0,
                    braking_torque_nm=12.0,
                ),
                continuous_torque_nm=9.0,
            )
        }
    )
    weaker = asymmetric.with_peak_torque(10.0)
    assert weaker.envelope.negative is not None
    assert weaker.envelope.negative.peak_torque_nm == 10.0
    assert weaker.envelope.negative.braking_torque_nm == 12.0  # an explicit limit is kept
    assert isinstance(weaker.protocol, MitProtocol) and weaker.protocol.torque_max_nm == 18.0
    with pytest.raises(ValueError, match="greater than 0"):
        asymmetric.with_peak_torque(-5.0)


def test_thermal_continuous_torque_is_consistent_with_rated() -> None:
    """Rated torque held forever settles the winding near the derating start (±3 K)."""
    for spec in default_catalog().values():
        assert spec.thermal is not None
        rated = spec.envelope.continuous_torque_nm
        settle = spec.thermal.steady_state_torque_nm(spec.thermal.derating_start_c)
        assert settle == pytest.approx(rated, rel=0.03), spec.name


def test_unknown_motor_lists_the_known_ones() -> None:
    with pytest.raises(ConfigError, match=r"unknown motor 'AK99'.*AK80-9"):
        default_catalog()["AK99"]


def _write(tmp_path: Path, data: object) -> Path:
    path = tmp_path / "catalog.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def _entry() -> dict[str, object]:
    return default_catalog()["AK80-9"].model_dump(mode="json")


def test_invalid_catalog_names_file_field_and_reason(tmp_path: Path) -> None:
    entry = _entry()
    entry["envelope"]["positive"]["knee_speed_rad_s"] = -1.0  # type: ignore[index]
    path = _write(tmp_path, [entry])
    with pytest.raises(ConfigError) as info:
        load_catalog(path)
    message = str(info.value)
    assert str(path) in message
    assert "envelope.positive.knee_speed_rad_s" in message
    assert "greater than 0" in message


def test_unknown_keys_are_errors(tmp_path: Path) -> None:
    entry = _entry()
    entry["peak_torque"] = 3
    with pytest.raises(ConfigError, match="peak_torque: Extra inputs are not permitted"):
        load_catalog(_write(tmp_path, [entry]))


def test_duplicate_names_are_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="duplicate motor name 'AK80-9'"):
        load_catalog(_write(tmp_path, [_entry(), _entry()]))


def test_a_catalog_must_be_a_list(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="YAML list of motors, got dict"):
        load_catalog(_write(tmp_path, {"AK80-9": _entry()}))


def test_unreadable_and_unparsable_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_motor_spec(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2", encoding="utf-8")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_motor_spec(bad)


def test_spec_file_round_trips(tmp_path: Path) -> None:
    spec = default_catalog()["CyberGear"]
    path = tmp_path / "cal.yaml"
    path.write_text(yaml.safe_dump(spec.model_dump(mode="json")), encoding="utf-8")
    assert load_motor_spec(path) == spec
