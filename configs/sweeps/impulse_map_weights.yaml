# The TSC-QP's push recovery against impulse over the HIL path, with its outputs weighted
# equally (W = I) and with the swing foot's height weighted 2 (the default) and 3
# (walk.qp.tsc.output_weights): 0.3 s pushes of 10, 20 and 30 N·s, forward and backward, at 4
# phases of one step = 72 cells of 8 s at 0.5 m/s (impulse_map.yaml: both controllers, 6.5 s).
#   hil sweep configs/sweeps/impulse_map_weights.yaml -o sweeps/impulse_map_weights
base:
  walk:
    controller: tsc
    speed_m_s: 0.5
    duration_s: 8.0
    pushes: [{time_s: 3.0, phase: 0.0, force_n: 0.0, duration_s: 0.3, body: torso}]
  telemetry: {enabled: false}
axes:
  walk.qp.tsc.output_weights: [[1, 1, 1, 1], [1, 1, 1, 2], [1, 1, 1, 3]]
  walk.pushes.0.phase: [0.0, 0.25, 0.5, 0.75]
  walk.pushes.0.force_n: [-100, -66.67, -33.33, 33.33, 66.67, 100]
