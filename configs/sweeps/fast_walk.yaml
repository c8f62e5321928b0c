# 1.2 m/s for 60 s over the HIL path (lock-step, virtual bus) against the step duration at
# speed and the actuator variant's peak torque, both controllers: 12 cells of 60 s
# (docs/controllers.md, "1.2 m/s for 60 s").
#   hil sweep configs/sweeps/fast_walk.yaml -o sweeps/fast_walk
base:
  walk: {speed_m_s: 1.2, duration_s: 60.0}
  telemetry: {enabled: false}
axes:
  walk.controller: [clf, tsc]
  walk.gait.fast_step_duration_s: [0.37, 0.40]
  motors.peak_torque_nm: [100, 110, 120]
