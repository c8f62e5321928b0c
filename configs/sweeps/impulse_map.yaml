# Push recovery against impulse over the HIL path: 0.3 s pushes of 10, 20 and 30 N·s, forward
# and backward, at 4 phases of one step, both controllers = 48 cells of 6.5 s at 0.5 m/s
# (push_map.yaml has the 0.1 s pushes).
#   hil sweep configs/sweeps/impulse_map.yaml -o sweeps/impulse_map
#   hil sweep plot sweeps/impulse_map --x walk.pushes.0.force_n --y walk.pushes.0.phase
# The phase is the push's start in the step that begins at the first touchdown after 3.0 s, as a
# fraction of the 0.42 s step.
base:
  walk:
    speed_m_s: 0.5
    duration_s: 6.5
    pushes: [{time_s: 3.0, phase: 0.0, force_n: 0.0, duration_s: 0.3, body: torso}]
  telemetry: {enabled: false}
axes:
  walk.controller: [clf, tsc]
  walk.pushes.0.phase: [0.0, 0.25, 0.5, 0.75]
  walk.pushes.0.force_n: [-100, -66.67, -33.33, 33.33, 66.67, 100]
