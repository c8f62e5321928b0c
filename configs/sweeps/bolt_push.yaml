# Bolt's push recovery over the HIL path: pushes of 0.1 s at mid-step while stepping in place,
# from behind, the front, the right and the left, of 1/8, 1/4, 1/2 and 3/4 of Bolt's weight
# (12.30 N: 1.54, 3.08, 6.15, 9.23 N), both controllers: 32 cells of 20 s, so that a push is
# judged 17 s after it (in 8 s cells some that fell later read recovered). The direct loop's table:
# `python -m bench.bench_bolt` (docs/robots.md).
#   hil sweep run configs/sweeps/bolt_push.yaml -o sweeps/bolt_push
base:
  wiring: ../robots/bolt/wiring.yaml
  walk:
    speed_m_s: 0.0
    duration_s: 20.0
    pushes: [{time_s: 3.0, phase: 0.5, force_n: 0.0, duration_s: 0.1}]   # on the base (base_link)
  telemetry: {enabled: false}
axes:
  walk.controller: [clf, tsc]
zip:
  - walk.pushes.0.force_n: [1.54, 3.08, 6.15, 9.23, -1.54, -3.08, -6.15, -9.23,
                             0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    walk.pushes.0.lateral_force_n: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                    1.54, 3.08, 6.15, 9.23, -1.54, -3.08, -6.15, -9.23]
