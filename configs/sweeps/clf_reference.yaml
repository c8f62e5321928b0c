# The CLF-QP's output reference (walk.qp.clf.reference_kp2 / reference_kd2; 0 is the source's
# minimum-norm cost, the default is ω 6 and 18 rad/s) against the two criteria it trades:
# 100 N × 0.3 s on the torso at mid-step, forward and backward, walking 0.5 m/s on the catalog's
# 90 N·m actuator (16 s), and 1.2 m/s for 60 s on 120 N·m. 8 references × 3 runs = 24 cells (docs/controllers.md, "The CLF-QP's output
# reference").
#   hil sweep configs/sweeps/clf_reference.yaml -o sweeps/clf_reference
# Rows of each gain vector: COM height, torso pitch, swing foot x, z; K_D = 2ω with K_P = ω².
base:
  walk:
    controller: clf
    pushes: [{time_s: 3.0, phase: 0.5, force_n: 0.0, duration_s: 0.3, body: torso}]
  telemetry: {enabled: false}
zip:
  - walk.qp.clf.reference_kp2:      # ω: COM height, swing foot (rad/s)
      - 0                           # none: the minimum-norm cost
      - [25, 0, 289, 289]           # 5, 17
      - [25, 0, 324, 324]           # 5, 18
      - [25, 0, 361, 361]           # 5, 19
      - [25, 0, 400, 400]           # 5, 20
      - [16, 0, 324, 324]           # 4, 18
      - [36, 0, 324, 324]           # 6, 18: the default
      - [49, 0, 324, 324]           # 7, 18
    walk.qp.clf.reference_kd2:
      - 0
      - [10, 0, 34, 34]
      - [10, 0, 36, 36]
      - [10, 0, 38, 38]
      - [10, 0, 40, 40]
      - [8, 0, 36, 36]
      - [12, 0, 36, 36]
      - [14, 0, 36, 36]
  - walk.speed_m_s: [0.5, 0.5, 1.2]
    walk.duration_s: [16.0, 16.0, 60.0]
    walk.pushes.0.force_n: [100, -100, 0]
    motors.peak_torque_nm: [90, 90, 120]
