# 1.0 m/s against the actuators' peak torque, both controllers, over the HIL path (lock-step,
# virtual bus): 10 cells of 20 s. The catalog's RABBIT-HD50 has 90 N·m.
#   hil sweep configs/sweeps/peak_torque.yaml -o sweeps/peak_torque
#   hil sweep plot sweeps/peak_torque --x motors.peak_torque_nm --y walk.controller \
#       --value mean_speed_m_s
base:
  walk: {speed_m_s: 1.0, duration_s: 20.0}
  telemetry: {enabled: false}
axes:
  walk.controller: [clf, tsc]
  motors.peak_torque_nm: [60, 70, 80, 90, 100]
