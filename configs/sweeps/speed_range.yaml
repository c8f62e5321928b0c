# The speed range over the HIL path (lock-step, virtual bus, catalog actuator), both
# controllers: 16 cells of 60 s.
#   hil sweep configs/sweeps/speed_range.yaml -o sweeps/speed_range
#   hil sweep plot sweeps/speed_range --x walk.speed_m_s --y walk.controller \
#       --value mean_speed_m_s
base:
  walk: {duration_s: 60.0}
  telemetry: {enabled: false}
axes:
  walk.controller: [clf, tsc]
  walk.speed_m_s: [-0.5, -0.25, 0.0, 0.25, 0.5, 0.75, 1.0, 1.2]
