# The walker over udp_multicast (two processes), CLF-QP, speeding up mid-run, one push.
#   hil run configs/experiments/walk_udp_clf.yaml --can-log out/walk_udp_clf.log
wiring: ../robots/rabbit/wiring.yaml
mode: lockstep
bus: {kind: udp_multicast}
walk:
  controller: clf
  speed_m_s: 0.25
  duration_s: 20
  speed_profile: [{time_s: 8, speed_m_s: 0.5}]
  pushes: [{time_s: 14, force_n: 40}]
