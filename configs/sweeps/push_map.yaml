# Push recovery over the HIL path: 4 push forces x 2 directions x 4 phases of one step x 2
# controllers = 64 cells, each a 5.5 s lock-step `hil run` at 0.5 m/s; 0.1 s pushes (5-20 N·s).
#   hil sweep configs/sweeps/push_map.yaml -o sweeps/push_map
#   hil sweep plot sweeps/push_map --x walk.pushes.0.force_n --y walk.pushes.0.phase
# The phase is the push's start in the step that begins at the first touchdown after 3.0 s, as a
# fraction of the 0.42 s step: each controller is pushed at the same phase of its own steps.
base:
  walk:
    speed_m_s: 0.5
    duration_s: 5.5
    pushes: [{time_s: 3.0, phase: 0.0, force_n: 0.0, duration_s: 0.1, body: torso}]
  telemetry: {enabled: false}   # nobody watches 64 runs live; --keep mcap needs it on
axes:
  walk.controller: [clf, tsc]
  walk.pushes.0.phase: [0.0, 0.25, 0.5, 0.75]
  walk.pushes.0.force_n: [-200, -150, -100, -50, 50, 100, 150, 200]
