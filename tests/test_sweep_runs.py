"""`hil sweep` as a user runs it: real cells (each a `hil run` process on the virtual bus),
results that match `hil run` of a cell's experiment bit for bit, resuming, and a cell that is
killed, hangs or is interrupted never costing the sweep its results or leaving a process."""

import csv
import json
import os
import shutil
import signal
import subprocess
from pathlib import Path

import pytest
from processes import HIL, finish, start
from sweep_processes import SHORT_S, cell_processes, long_cell, wait_for, write_sweep

LONG_S = 61.5
"""A cell that runs long enough to be killed or interrupted."""
RUN_SPECIFIC = ("run_id", "wall_s")
"""What differs between two runs of one experiment (the rest must not)."""


def sweep(*args: str, timeout_s: float = 600.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*HIL, "sweep", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )


@pytest.fixture(scope="module")
def finished(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[Path, subprocess.CompletedProcess[str]]:
    """Two cells (one per controller), run with two workers, their CAN logs kept."""
    folder = tmp_path_factory.mktemp("sweep")
    spec = write_sweep(folder, "{walk.controller: [clf, tsc], walk.speed_m_s: [0.3]}")
    done = sweep(
        str(spec),
        "-o",
        str(folder / "out"),
        "--workers",
        "2",
        "--keep",
        "can-log",
        "--json",
        str(folder / "summary.json"),
    )
    assert done.returncode == 0, done.stderr
    return folder / "out", done


def rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "results.csv").open() as handle:
        return list(csv.DictReader(handle))


def test_every_cell_is_a_row_with_its_inputs_and_figures(
    finished: tuple[Path, subprocess.CompletedProcess[str]],
) -> None:
    out, done = finished
    table = rows(out)
    assert [(r["cell"], r["walk.controller"], r["outcome"]) for r in table] == [
        ("0", "clf", "walked"),
        ("1", "tsc", "walked"),
    ]
    for row in table:
        assert float(row["distance_m"]) > 0.02  # it stepped off
        assert int(row["frames_sent"]) > 1000 and row["missed_replies"] == "0"
        assert float(row["process_s"]) > float(row["wall_s"]) > 0
        assert (out / "cells" / row["cell_id"] / "can.log").stat().st_size > 10_000
    assert "[2/2] cell" in done.stderr and "left ~0:00" in done.stderr
    assert "2 of 2 cells (2 run now, 0 finished before)" in done.stdout
    assert (out / "results.parquet").is_file()
    summary = json.loads((out.parent / "summary.json").read_text())
    assert summary["cells"] == summary["finished"] == summary["ran_now"] == 2
    assert summary["outcomes"] == {"walked": 2} and not summary["interrupted"]


def test_a_cell_equals_hil_run_of_its_experiment_file_bit_for_bit(
    finished: tuple[Path, subprocess.CompletedProcess[str]], tmp_path: Path
) -> None:
    out, _ = finished
    cell = out / "cells" / rows(out)[0]["cell_id"]
    shown = sweep("show", str(out), "0")
    assert shown.returncode == 0, shown.stderr
    assert f"# reproduce: hil run {cell / 'experiment.yaml'}" in shown.stdout
    again = subprocess.run(
        [
            *HIL,
            "run",
            str(cell / "experiment.yaml"),
            "--can-log",
            str(tmp_path / "can.log"),
            "--json",
            str(tmp_path / "summary.json"),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "can.log").read_bytes() == (cell / "can.log").read_bytes()
    ours, theirs = (
        json.loads(p.read_text()) for p in (cell / "summary.json", tmp_path / "summary.json")
    )
    for key in RUN_SPECIFIC:
        ours.pop(key), theirs.pop(key)
    assert ours == theirs


def test_a_rerun_skips_the_finished_cells_and_runs_the_rest(
    finished: tuple[Path, subprocess.CompletedProcess[str]], tmp_path: Path
) -> None:
    out, _ = finished
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    spec = out.parent / "sweep.yaml"
    nothing = sweep(str(spec), "-o", str(copy))
    assert nothing.returncode == 0, nothing.stderr
    assert "(0 run now, 2 finished before)" in nothing.stdout
    (copy / "cells" / rows(copy)[1]["cell_id"] / "run.json").unlink()
    one = sweep(str(spec), "-o", str(copy), "--workers", "1")
    assert one.returncode == 0, one.stderr
    assert "(1 run now, 1 finished before)" in one.stdout
    assert rows(copy) == [{**r, **_run_columns(r, rows(copy))} for r in rows(out)]


def _run_columns(row: dict[str, str], new: list[dict[str, str]]) -> dict[str, str]:
    """The new file's wall times for this row (the only columns a rerun may change)."""
    match = next(r for r in new if r["cell_id"] == row["cell_id"])
    return {k: match[k] for k in ("wall_s", "process_s")}


def test_the_heat_map_plots_any_results_column(
    finished: tuple[Path, subprocess.CompletedProcess[str]], tmp_path: Path
) -> None:
    out, _ = finished
    for value in ("outcome", "distance_m"):
        png = tmp_path / f"{value}.png"
        done = sweep(
            "plot",
            str(out),
            "--x",
            "walk.controller",
            "--y",
            "walk.speed_m_s",
            "--value",
            value,
            "-o",
            str(png),
        )
        assert done.returncode == 0, done.stderr
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5_000
    wrong = sweep("plot", str(out), "--x", "walk.controller", "--y", "nope")
    assert wrong.returncode == 1
    assert (
        "no column 'nope' in the results (columns: cell, cell_id, walk.controller" in wrong.stderr
    )


def test_a_killed_cell_is_an_error_row_and_the_sweep_finishes(tmp_path: Path) -> None:
    spec = write_sweep(tmp_path, f"{{walk.duration_s: [{SHORT_S}, {LONG_S}]}}")
    process = start(*HIL, "sweep", str(spec), "-o", str(tmp_path / "out"), "--workers", "2")
    try:
        wait_for(lambda: long_cell(str(tmp_path), LONG_S), 300, "the long cell running")
        os.kill(long_cell(str(tmp_path), LONG_S), signal.SIGKILL)
        out, err = finish(process, 300)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 1, err
    table = rows(tmp_path / "out")
    assert [(r["outcome"], r["message"]) for r in table] == [
        ("walked", "walked"),
        ("error", "killed by SIGKILL"),
    ]
    assert "killed by SIGKILL" in out
    assert cell_processes(str(tmp_path)) == {}


def test_a_hung_cell_times_out_as_an_error_row(tmp_path: Path) -> None:
    spec = write_sweep(tmp_path, f"{{walk.duration_s: [{LONG_S}]}}")
    done = sweep(str(spec), "-o", str(tmp_path / "out"), "--timeout-s", "4")
    assert done.returncode == 1, done.stderr
    assert [(r["outcome"], r["message"]) for r in rows(tmp_path / "out")] == [
        ("error", "timed out after 4 s")
    ]
    assert cell_processes(str(tmp_path)) == {}


def test_ctrl_c_keeps_the_finished_rows_and_ends_every_cell(tmp_path: Path) -> None:
    spec = write_sweep(tmp_path, f"{{walk.duration_s: [{SHORT_S}, {LONG_S}]}}")
    out = tmp_path / "out"
    process = start(*HIL, "sweep", str(spec), "-o", str(out), "--workers", "2")
    try:
        wait_for(
            lambda: (out / "results.csv").is_file() and len(rows(out)) == 1,
            300,
            "the short cell's row",
        )
        wait_for(lambda: long_cell(str(tmp_path), LONG_S), 60, "the long cell running")
        os.killpg(process.pid, signal.SIGINT)
        _, err = finish(process, 120)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 130, err
    assert "interrupted: run the same command again to finish" in err
    assert [r["outcome"] for r in rows(out)] == ["walked"]
    assert cell_processes(str(tmp_path)) == {}


def test_a_sweep_killed_with_sigkill_leaves_no_cell_running(tmp_path: Path) -> None:
    spec = write_sweep(tmp_path, f"{{walk.duration_s: [{LONG_S}]}}")
    process = start(*HIL, "sweep", str(spec), "-o", str(tmp_path / "out"))
    try:
        wait_for(lambda: long_cell(str(tmp_path), LONG_S), 300, "the cell running")
        os.killpg(process.pid, signal.SIGKILL)  # the sweep's group only: cells have their own
        finish(process, 60)
        wait_for(lambda: not cell_processes(str(tmp_path)), 30, "the cell gone with its sweep")
    finally:
        for pid in cell_processes(str(tmp_path)):
            os.kill(pid, signal.SIGKILL)


def test_bad_sweep_input_is_one_line_before_anything_runs(tmp_path: Path) -> None:
    typo = write_sweep(tmp_path, "{walk.sped_m_s: [0.5]}")
    done = sweep(str(typo), "-o", str(tmp_path / "out"))
    assert done.returncode == 1
    assert done.stderr.strip().endswith("walk.sped_m_s: Extra inputs are not permitted")
    assert len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()
    keep = sweep(str(typo), "--keep", "video")
    assert keep.returncode == 2 and "video: choose from can-log, mcap" in keep.stderr
    (tmp_path / "empty").mkdir()
    missing = sweep("show", str(tmp_path / "empty"), "0")
    assert missing.returncode == 1
    assert "not a sweep's results folder (no sweep.json)" in missing.stderr
