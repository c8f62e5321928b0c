"""Sweep files: how axes expand into cells, and every mistake refused before a run starts."""

import os
from pathlib import Path

import pytest

import configs
from hil.config.experiment import Experiment
from hil.errors import ConfigError
from hil.sweep.results import read_results, write_results
from hil.sweep.spec import load_sweep


def sweep_file(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "sweep.yaml"
    path.write_text(text)
    return path


def test_the_axes_make_the_full_grid_the_last_axis_fastest(tmp_path: Path) -> None:
    sweep = load_sweep(
        sweep_file(
            tmp_path,
            "axes: {walk.controller: [clf, tsc], walk.speed_m_s: [0.25, 0.5, 0.75]}\n",
        )
    )
    assert sweep.keys == ("walk.controller", "walk.speed_m_s")
    assert [tuple(c.assignments.values()) for c in sweep.cells] == [
        ("clf", 0.25),
        ("clf", 0.5),
        ("clf", 0.75),
        ("tsc", 0.25),
        ("tsc", 0.5),
        ("tsc", 0.75),
    ]
    assert [c.index for c in sweep.cells] == list(range(6))
    assert sweep.cells[4].experiment == {"walk": {"controller": "tsc", "speed_m_s": 0.5}}
    assert len({c.cell_id for c in sweep.cells}) == 6


def test_zip_groups_random_samples_and_repeats(tmp_path: Path) -> None:
    text = """
axes: {walk.controller: [clf, tsc]}
zip: [{walk.speed_m_s: [0.5, 1.0], walk.gait.step_duration_s: [0.42, 0.38]}]
random: {samples: 3, seed: 7, keys: {walk.hold_s: {uniform: [0.2, 0.4]}}}
repeats: 2
"""
    sweep = load_sweep(sweep_file(tmp_path, text))
    assert len(sweep.cells) == 2 * 2 * 3 * 2
    assert sweep.keys == (
        "walk.controller",
        "walk.speed_m_s",
        "walk.gait.step_duration_s",
        "walk.hold_s",
        "faults.seed",
    )
    pairs = {
        (c.assignments["walk.speed_m_s"], c.assignments["walk.gait.step_duration_s"])
        for c in sweep.cells
    }
    assert pairs == {(0.5, 0.42), (1.0, 0.38)}
    holds = sorted({c.assignments["walk.hold_s"] for c in sweep.cells})
    assert len(holds) == 3 and all(0.2 <= h < 0.4 for h in holds)
    assert holds == sorted({c.assignments["walk.hold_s"] for c in load_sweep(sweep.path).cells})
    assert {c.assignments["faults.seed"] for c in sweep.cells} == {0, 1}


def test_a_cell_id_is_the_experiment_not_its_spelling(tmp_path: Path) -> None:
    explicit = load_sweep(sweep_file(tmp_path, "axes: {walk.speed_m_s: [0.5]}\n")).cells[0]
    (tmp_path / "b").mkdir()
    default = load_sweep(
        sweep_file(tmp_path / "b", "axes: {walk.controller: [tsc]}\n")  # both the defaults
    ).cells[0]
    assert explicit.cell_id == default.cell_id


def test_a_base_file_with_a_relative_wiring_path_resolves_from_that_file(tmp_path: Path) -> None:
    wiring = configs.path("robots/rabbit/wiring.yaml")
    (tmp_path / "exp").mkdir()
    relative = os.path.relpath(wiring, tmp_path / "exp")
    (tmp_path / "exp" / "base.yaml").write_text(f"wiring: {relative}\nwalk: {{duration_s: 3}}\n")
    sweep = load_sweep(sweep_file(tmp_path, "base: exp/base.yaml\naxes: {walk.speed_m_s: [0.1]}\n"))
    assert sweep.cells[0].experiment["walk"] == {"duration_s": 3, "speed_m_s": 0.1}
    assert Path(sweep.cells[0].experiment["wiring"]) == wiring.resolve()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("axes: {walk.sped_m_s: [0.5]}\n", "cell 0 (walk.sped_m_s=0.5): walk.sped_m_s: Extra"),
        ("axes: {walk.speed_m_s: [0.5, 5.0]}\n", "cell 1 (walk.speed_m_s=5.0): walk.speed_m_s:"),
        ("axes: {walk.controller: [clf, lqr]}\n", "cell 1 (walk.controller=lqr)"),
        (
            "axes: {walk.pushes.0.force_n: [50]}\n",
            "walk.pushes.0.force_n: the base has no walk.pushes: put the list item in the base",
        ),
        (
            "base: {walk: {pushes: []}}\naxes: {walk.pushes.0.force_n: [50]}\n",
            "walk.pushes.0.force_n: walk.pushes is a list of 0 in the base",
        ),
        ("axes: {walk.speed_m_s.x: [1]}\n", "walk.speed_m_s: Input should be a valid number"),
        (
            "base: {walk: {speed_m_s: 0.5}}\naxes: {walk.speed_m_s.x: [1]}\n",
            "walk.speed_m_s.x: walk.speed_m_s is a value, not a section",
        ),
        (
            "axes: {walk.speed_m_s: [0.5]}\nzip: [{walk.speed_m_s: [0.5]}]\n",
            "walk.speed_m_s is set by two axes",
        ),
        ("zip: [{walk.speed_m_s: [0.5], walk.hold_s: [1, 2]}]\n", "zip.0: lists of different"),
        ("axes: {walk.speed_m_s: []}\n", "an axis has no values"),
        ("axis: {walk.speed_m_s: [1]}\n", "axis: Extra inputs are not permitted"),
        ("axes: {motors.peak_torque_nm: [-10]}\n", "motors.peak_torque_nm"),
        ("axes: {rig.lockstep_motors: [[left_nose]]}\n", "left_nose not a joint"),
        ("base: missing.yaml\n", "missing.yaml: cannot read: no such file"),
    ],
)
def test_a_mistake_is_an_error_naming_the_cell_and_key(
    tmp_path: Path, text: str, message: str
) -> None:
    with pytest.raises(ConfigError) as raised:
        load_sweep(sweep_file(tmp_path, text))
    assert message in str(raised.value), str(raised.value)


def test_every_shipped_sweep_validates_all_its_cells() -> None:
    cells = {f.name: len(load_sweep(f).cells) for f in configs.path("sweeps").glob("*.yaml")}
    assert cells == {
        "bolt_push.yaml": 32,
        "bolt_walk.yaml": 12,
        "clf_reference.yaml": 24,
        "fast_walk.yaml": 12,
        "impulse_map.yaml": 48,
        "impulse_map_clf_reference.yaml": 48,
        "impulse_map_weights.yaml": 72,
        "peak_torque.yaml": 24,
        "push_map.yaml": 64,
        "push_peak.yaml": 12,
        "speed_range.yaml": 16,
    }


def test_a_sweep_over_bolt_takes_the_robots_walking_defaults() -> None:
    """Bolt's wiring in the base brings its 3D gait and gains to every cell, under the cell's
    own keys."""
    sweep = load_sweep(configs.path("sweeps/bolt_walk.yaml"))
    experiments = [Experiment.model_validate(cell.experiment) for cell in sweep.cells]
    assert all(e.walk.gait.lateral is not None for e in experiments)
    assert {e.walk.lateral_speed_m_s for e in experiments} == {0.0, 0.15, -0.15}
    assert experiments[0].walk.qp.tsc.heading_weight == 0.3


def test_the_shipped_push_map_is_64_cells() -> None:
    sweep = load_sweep(configs.path("sweeps/push_map.yaml"))
    assert len(sweep.cells) == 64
    assert sweep.keys == ("walk.controller", "walk.pushes.0.phase", "walk.pushes.0.force_n")


def test_results_keep_mixed_columns_and_write_a_header_with_no_row(tmp_path: Path) -> None:
    keys = ("walk.speed_m_s",)
    write_results(tmp_path, [], keys)
    assert (tmp_path / "results.csv").read_text().startswith("cell,cell_id,walk.speed_m_s,outcome")
    assert read_results(tmp_path) == []
    rows = [
        {"cell": 1, "cell_id": "b", "walk.speed_m_s": "fast", "outcome": "error"},
        {"cell": 0, "cell_id": "a", "walk.speed_m_s": 0.5, "outcome": "walked", "steps": 3},
    ]
    write_results(tmp_path, rows, keys)
    read = read_results(tmp_path)
    assert [r["cell_id"] for r in read] == ["a", "b"]
    assert [r["walk.speed_m_s"] for r in read] == ["0.5", "fast"]
    assert read[0]["steps"] == 3 and read[1]["steps"] is None
