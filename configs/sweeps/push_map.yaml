# Push recovery over the HIL path: 4 push forces x 2 directions x 4 phases of one step x 2
# controllers = 64 cells, each a 5.5 s lock-step `hil run` at 0.5 m/s.
#   hil sweep configs/sweeps/push_map.yaml -o sweeps/push_map
#   hil sweep plot sweeps/push_map --x walk.pushes.0.force_n --y walk.pushes.0.time_s
# The phases: at 0.5 m/s the walker touches down every 0.42 s (0.72 + 0.42 k s in the direct
# loop), so 3.24, 3.345, 3.45 and 3.555 s are 0, 1/4, 1/2 and 3/4 into the step from 3.24 s.
base:
  walk:
    speed_m_s: 0.5
    duration_s: 5.5
    pushes: [{time_s: 3.24, force_n: 0.0, duration_s: 0.1, body: torso}]
  telemetry: {enabled: false}   # nobody watches 64 runs live; --keep mcap needs it on
axes:
  walk.controller: [clf, tsc]
  walk.pushes.0.time_s: [3.24, 3.345, 3.45, 3.555]
  walk.pushes.0.force_n: [-200, -150, -100, -50, 50, 100, 150, 200]
