# RABBIT's wiring: one CAN bus per leg (two MIT-mode motors each), as real robots split motors
# across buses to keep each under ~70% load at 1 kHz.
robot: robot.yaml
joints:
  left_hip:   {motor: RABBIT-HD50, bus: can0, can_id: 1, direction: 1, zero_offset_rad: 0.0}
  left_knee:  {motor: RABBIT-HD50, bus: can0, can_id: 2, direction: 1, zero_offset_rad: 0.0}
  right_hip:  {motor: RABBIT-HD50, bus: can1, can_id: 1, direction: 1, zero_offset_rad: 0.0}
  right_knee: {motor: RABBIT-HD50, bus: can1, can_id: 2, direction: 1, zero_offset_rad: 0.0}
