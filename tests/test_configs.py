"""The configs package: robot, wiring and experiment files found where the package is installed."""

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path, PurePosixPath

import pytest
import yaml
from click.testing import CliRunner

import configs
from controller.robot_description import load_robot_description
from hil.cli import cli
from hil.config.experiment import load_experiment
from hil.config.wiring import load_wiring

ROOT = Path(__file__).parents[1]
PACKAGE = Path(configs.__file__).parent
ROBOT_FILES = [
    "robots/rabbit/robot.xml",
    "robots/rabbit/scene.xml",
    "robots/rabbit/robot.yaml",
    "robots/rabbit/wiring.yaml",
    "robots/rabbit/wiring_one_bus.yaml",
    "robots/bolt/robot.yaml",
    "experiments/walk_udp_clf.yaml",
]


def test_path_names_packaged_files_and_refuses_others() -> None:
    for name in ROBOT_FILES:
        assert configs.path(name) == PACKAGE / name
        assert configs.path(name).is_file()
    assert configs.path("robots").is_dir()
    with pytest.raises(FileNotFoundError, match=r"no packaged config 'robots/x\.yaml'"):
        configs.path("robots/x.yaml")
    for outside in ("../pyproject.toml", "/etc/hostname", ""):
        with pytest.raises(ValueError, match="a relative path inside configs/"):
            configs.path(outside)


def test_every_packaged_robot_wiring_and_experiment_loads() -> None:
    descriptions = sorted(configs.path("robots").glob("*/robot.yaml"))
    assert [d.parent.name for d in descriptions] == ["bolt", "rabbit"]
    for description in descriptions:
        assert load_robot_description(description).name == description.parent.name
    for wiring in sorted(configs.path("robots").glob("*/wiring*.yaml")):
        assert load_wiring(wiring).description.name == wiring.parent.name
    for experiment in sorted(configs.path("experiments").glob("*.yaml")):
        load_experiment(experiment).load_wiring()


@pytest.mark.parametrize("command", ["walk", "run"])
def test_help_shows_no_path_of_this_machine(command: str) -> None:
    result = CliRunner().invoke(cli, [command, "--help"])
    assert result.exit_code == 0, result.output
    assert str(ROOT) not in result.output and str(PACKAGE) not in result.output
    assert "rabbit" in result.output


def referenced_files(archive: zipfile.ZipFile) -> dict[str, str]:
    """Every file a shipped YAML or scene names (model, scene, robot, calibration, wiring,
    include), as a wheel member, by the member that names it."""
    references: dict[str, str] = {}

    def add(member: str, target: str) -> None:
        references[str(PurePosixPath(member).parent / target)] = member

    for member in sorted(m for m in archive.namelist() if m.startswith("configs/")):
        text = archive.read(member).decode("utf-8")
        if member.endswith(".yaml"):
            document = yaml.safe_load(text)
            for key in ("model", "scene", "robot", "wiring"):
                target = document.get(key)
                if isinstance(target, str) and not target.startswith("example-robot-data:"):
                    add(member, target)
            for joint in (document.get("joints") or {}).values():
                if "calibration" in joint:
                    add(member, joint["calibration"])
        elif member.endswith(".xml"):
            for include in ET.fromstring(text).iter("include"):
                add(member, include.attrib["file"])
    return references


def normalized(member: str) -> str:
    """`configs/experiments/../robots/x` as `configs/robots/x`."""
    parts: list[str] = []
    for part in PurePosixPath(member).parts:
        if part == "..":
            parts.pop()
        else:
            parts.append(part)
    return "/".join(parts)


def setuptools_builds_here() -> bool:
    """Whether this interpreter's setuptools meets pyproject's build requirement (then the
    build needs no registry: --no-build-isolation)."""
    try:
        return int(version("setuptools").split(".")[0]) >= 77
    except PackageNotFoundError:
        return False


@pytest.mark.slow
def test_wheel_ships_the_configs_and_they_resolve_from_the_install(tmp_path: Path) -> None:
    source = tmp_path / "source"  # a copy: a stale build/ in the tree would leak into the wheel
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, source / name)
    for package in ("hil", "controller", "motor_models", "configs"):
        shutil.copytree(
            ROOT / package,
            source / package,
            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"),
        )
    isolation = ["--no-build-isolation"] if setuptools_builds_here() else []
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", *isolation, "-w", "dist", str(source)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert built.returncode == 0, built.stdout + built.stderr
    (wheel,) = (tmp_path / "dist").glob("qp_hil-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        members = set(archive.namelist())
        references = referenced_files(archive)
        archive.extractall(tmp_path / "site")
    shipped = {f"configs/{name}" for name in ROBOT_FILES} | {"configs/__init__.py"}
    assert shipped <= members, sorted(shipped - members)
    tracked = {f"configs/{p.relative_to(PACKAGE).as_posix()}" for p in PACKAGE.rglob("*.*")}
    assert {m for m in tracked if m.endswith((".xml", ".yaml"))} <= members
    assert {"configs/robots/rabbit/robot.xml", "configs/robots/rabbit/robot.yaml"} <= {
        normalized(r) for r in references
    }
    missing = {r: by for r, by in references.items() if normalized(r) not in members}
    assert not missing, f"named but not in the wheel: {missing}"

    # The installed package (the unpacked wheel, nothing else of this tree on the path), run
    # from an empty directory: the helper resolves there and the default wiring loads.
    empty = tmp_path / "empty"
    empty.mkdir()
    probe = (
        "import configs, hil.config.experiment as e; from pathlib import Path\n"
        "wiring = e.Experiment().load_wiring()\n"
        "print(Path(configs.__file__).parent, Path(e.__file__).parents[2], e.DEFAULT_WIRING,\n"
        "      wiring.description.scene)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", probe],
        cwd=empty,
        env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(tmp_path / "site"), "MPLBACKEND": "Agg"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    package, hil_root, wiring, scene = (Path(p) for p in result.stdout.split())
    site = (tmp_path / "site").resolve()
    assert package == site / "configs" and hil_root == site
    assert wiring == site / "configs/robots/rabbit/wiring.yaml" and wiring.is_file()
    assert scene == site / "configs/robots/rabbit/scene.xml" and scene.is_file()
