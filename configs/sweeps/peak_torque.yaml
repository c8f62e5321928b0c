# 1.0 and 1.2 m/s against the actuators' peak torque, both controllers, over the HIL path
# (lock-step, virtual bus): 24 cells of 20 s. The catalog's RABBIT-HD50 has 90 N·m.
#   hil sweep configs/sweeps/peak_torque.yaml -o sweeps/peak_torque
#   hil sweep plot sweeps/peak_torque --x motors.peak_torque_nm --y walk.speed_m_s \
#       --value mean_speed_m_s
base:
  walk: {speed_m_s: 1.0, duration_s: 20.0}
  telemetry: {enabled: false}
axes:
  walk.controller: [clf, tsc]
  walk.speed_m_s: [1.0, 1.2]
  motors.peak_torque_nm: [70, 80, 90, 100, 110, 120]
