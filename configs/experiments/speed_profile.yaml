# Across the speed range in one run over the HIL path (lock-step, virtual bus): forward up to
# 1.0 m/s, back down, backward to -0.5 m/s and to a stop, 60 s (docs/controllers.md).
#   hil run configs/experiments/speed_profile.yaml --controller clf --record out/profile.mcap
walk:
  speed_m_s: 0.25
  duration_s: 60
  speed_profile:
    - {time_s: 6, speed_m_s: 0.5}
    - {time_s: 12, speed_m_s: 0.75}
    - {time_s: 18, speed_m_s: 1.0}
    - {time_s: 28, speed_m_s: 0.5}
    - {time_s: 34, speed_m_s: 0.0}
    - {time_s: 40, speed_m_s: -0.25}
    - {time_s: 46, speed_m_s: -0.5}
    - {time_s: 54, speed_m_s: 0.0}
telemetry: {enabled: false}
