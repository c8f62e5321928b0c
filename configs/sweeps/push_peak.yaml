# The 30 N·s forward push (100 N × 0.3 s on the torso at mid-step, walking 0.5 m/s) over the
# HIL path against the actuator variant's peak torque, both controllers: 12 cells of 8 s
# (docs/controllers.md, "Push recovery"). The direct loop of one cell: `hil run` of the cell's
# experiment with --compare.
#   hil sweep configs/sweeps/push_peak.yaml -o sweeps/push_peak
base:
  walk:
    speed_m_s: 0.5
    duration_s: 8.0
    pushes: [{time_s: 3.0, phase: 0.5, force_n: 100.0, duration_s: 0.3, body: torso}]
  telemetry: {enabled: false}
axes:
  walk.controller: [clf, tsc]
  motors.peak_torque_nm: [90, 100, 110, 120, 130, 150]
