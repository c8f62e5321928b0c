# The impulse map of the CLF-QP without and with its output reference (walk.qp.clf.reference_kp2,
# reference_kd2: 0 is the source's minimum-norm cost; [36, 0, 324, 324] and [12, 0, 36, 36], the
# default, put ω 6 rad/s on the COM height and 18 on the swing foot), over the HIL path:
# 0.3 s pushes of 10, 20 and 30 N·s both ways at 4 phases, 8 s at 0.5 m/s = 48 cells
# (docs/controllers.md, "The CLF-QP's output reference").
#   hil sweep configs/sweeps/impulse_map_clf_reference.yaml -o sweeps/impulse_map_clf_reference
base:
  walk:
    controller: clf
    speed_m_s: 0.5
    duration_s: 8.0
    pushes: [{time_s: 3.0, phase: 0.0, force_n: 0.0, duration_s: 0.3, body: torso}]
  telemetry: {enabled: false}
zip:
  - walk.qp.clf.reference_kp2: [0, [36, 0, 324, 324]]
    walk.qp.clf.reference_kd2: [0, [12, 0, 36, 36]]
axes:
  walk.pushes.0.phase: [0.0, 0.25, 0.5, 0.75]
  walk.pushes.0.force_n: [-100, -66.67, -33.33, 33.33, 66.67, 100]
