# RABBIT with all four MIT-mode motors on one bus: at 1 kHz their commands and replies, with the
# IMU and contact frames, ask more of a 500 kbit/s bus than it has (the timed bus shows it).
robot: robot.yaml
joints:
  left_hip:   {motor: RABBIT-HD50, bus: can0, can_id: 1, direction: 1, zero_offset_rad: 0.0}
  left_knee:  {motor: RABBIT-HD50, bus: can0, can_id: 2, direction: 1, zero_offset_rad: 0.0}
  right_hip:  {motor: RABBIT-HD50, bus: can0, can_id: 3, direction: 1, zero_offset_rad: 0.0}
  right_knee: {motor: RABBIT-HD50, bus: can0, can_id: 4, direction: 1, zero_offset_rad: 0.0}
