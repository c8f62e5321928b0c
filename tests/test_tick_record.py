"""The tick record is what every consumer reads: the run's log has one column per field of
`WalkTick`, one row per tick, and the controller node keeps one `ControllerTick` per computed
tick, whose values the telemetry publishes."""

from dataclasses import fields

import numpy as np

import configs
from controller.walk_run import WalkConfig, WalkLog, WalkTick
from hil.config.wiring import load_wiring
from hil.rig.direct import run_direct

WIRING = load_wiring(configs.path("robots/rabbit/wiring.yaml"))


def test_the_log_has_a_column_per_record_field_and_a_row_per_tick() -> None:
    config = WalkConfig(duration_s=0.5, hold_s=0.2)
    log = run_direct(WIRING.description, WIRING, config)
    n = round(config.duration_s / config.dt_s)
    log_columns = {f.name for f in fields(WalkLog)} - {"config", "events", "fall_reason"}
    record_fields = {f.name for f in fields(WalkTick)}
    assert record_fields == log_columns - {"fall_time_s"}
    for name in record_fields:
        assert len(getattr(log, name)) == n, name
    standing, walking = log.stance < 0, log.stance >= 0
    assert standing[:200].all() and walking[200:].all()
    assert np.isnan(log.outputs[standing]).all() and np.isfinite(log.outputs[walking]).all()
    assert (log.qp_time_s[standing] == 0).all() and (log.qp_time_s[walking] > 0).all()
    assert (log.controller_time_s >= log.qp_time_s).all()


def test_an_empty_run_gives_empty_columns() -> None:
    log = WalkLog.of(WalkConfig(), [], [])
    assert all(len(getattr(log, f.name)) == 0 for f in fields(WalkTick))
    assert log.stance.dtype == np.int8 and log.qp_success.dtype == np.bool_
