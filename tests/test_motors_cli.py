from pathlib import Path

import yaml
from click.testing import CliRunner

from hil.cli import cli
from motor_models.catalog import default_catalog


def run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(cli, list(args))
    return result.exit_code, result.output


def test_list_shows_every_catalog_entry() -> None:
    code, out = run("motors", "list")
    assert code == 0
    for name in default_catalog():
        assert name in out
    assert "RABBIT-HD50" in out and "90.00" in out


def test_show_prints_the_envelope_table() -> None:
    code, out = run("motors", "show", "RABBIT-HD50", "--points", "9")
    assert code == 0
    rows = [line.split() for line in out.splitlines() if line.strip()[:1] in "-0123456789"]
    table = {float(r[0]): (float(r[1]), float(r[2])) for r in rows if len(r) == 5}
    assert table[0.0] == (-90.0, 90.0)
    assert table[5.5] == (-90.0, 67.5)
    assert table[11.0] == (-90.0, 0.0)


def test_show_derates_with_temperature() -> None:
    code, out = run("motors", "show", "RABBIT-HD50", "--points", "3", "--temperature-c", "105")
    assert code == 0
    assert "derating at 105 °C: 0.500" in out
    assert "-45.000      45.000" in out


def test_show_accepts_a_spec_file(tmp_path: Path) -> None:
    spec = default_catalog()["AK70-10"].model_dump(mode="json")
    spec["name"] = "AK70-10-unit-7"
    path = tmp_path / "unit.yaml"
    path.write_text(yaml.safe_dump(spec), encoding="utf-8")
    code, out = run("motors", "show", str(path))
    assert code == 0 and "AK70-10-unit-7" in out


def test_plot_writes_a_png(tmp_path: Path) -> None:
    target = tmp_path / "env.png"
    code, out = run("motors", "plot", "AK80-9", "-o", str(target))
    assert code == 0 and f"wrote {target}" in out
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert target.stat().st_size > 20_000


def test_unknown_motor_is_a_clear_error() -> None:
    result = CliRunner().invoke(cli, ["motors", "show", "AK99"])
    assert result.exit_code != 0
    assert "unknown motor 'AK99'" in str(result.exception)


def test_main_maps_library_errors_to_exit_code_1(monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    import pytest

    from hil.cli import main

    monkeypatch.setattr("sys.argv", ["hil", "motors", "show", "AK99"])
    with pytest.raises(SystemExit) as info:
        main()
    assert info.value.code == 1
    assert "error: unknown motor 'AK99'" in capsys.readouterr().err
