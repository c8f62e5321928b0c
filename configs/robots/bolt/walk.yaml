# Bolt's walking defaults: the `walk` section an experiment or `hil walk --wiring
# configs/robots/bolt/wiring.yaml` starts from (robot.yaml names this file). Keys as in an
# experiment's walk section (controller/walk_run.py WalkConfig); what they give goes on top.
speed_m_s: 0.4
standby_kp_nm_per_rad: 5.0     # the gantry holds 1.25 kg: the walker's 400 N·m/rad would chatter
standby_kd_nm_s_per_rad: 0.2
gait:
  com_height_m: 0.30           # the COM stands at 0.31 m in the held pose
  torso_pitch_rad: 0.0
  step_duration_s: 0.25
  fast_step_duration_s: 0.25
  swing_height_m: 0.05
  touchdown_velocity_m_s: 0.2
  max_step_length_m: 0.25
  # A foot that cannot reach the sagittal law's target lands in 0.1 s: without it pushes of 3/4
  # of the weight from behind or in front felled both controllers in the direct loop, and half
  # of it the CLF-QP over HIL (docs/robots.md).
  clamped_step_remaining_s: 0.1
  speed_correction_limit_m_s: 0.3
  lip_point: com               # the torso frame sits 1.8 cm ahead of the COM: stepping in place
                               # on it walked backward at 0.13 m/s
  lateral:                     # the 3D H-LIP's lateral period-2 orbit
    step_width_m: 0.12
    min_step_width_m: 0.05
    max_step_width_m: 0.25
    # No yaw joint: the steps are placed in a frame turned against the heading error, by
    # 3 × (its error) walking forward or backward, 1 × walking sideways (docs/robots.md).
    steering_gains: [3.0, 1.0]
    # ... and against the heading's rate (k_dx, k_dy): without it the heading swung 0-50°
    # sideways, and ±10° walking backward (the CLF-QP over HIL, 12% short of its speed).
    steering_rate_gains: [1.0, 4.0]
    # Walking sideways Bolt turns toward where it walks: the heading task is fed the yaw
    # acceleration against it, −50 v_y rad/s² (without it the heading reached 15-21° over HIL).
    heading_feedforward_rad_s2_per_m_s: 50.0
    speed_integral_gain: 0.4   # without it the CLF-QP drifted sideways at 0.12 m/s over HIL
    # A foot that cannot land where the lateral law wants it lands in 0.1 s: without it side
    # pushes of a quarter of the weight felled both controllers (docs/robots.md).
    clamped_step_remaining_s: 0.1
qp:
  # Bolt's legs have no yaw joint: its heading is a low-priority task of the QP (heading_*).
  # Without it both controllers' headings wandered 70-160° in 20 s (docs/robots.md). Walking
  # sideways the robot turns toward where it walks; kp 40 holds it nearer than 16 did, 80 cost
  # speed walking backward, a weight over 0.3 made it fall sideways.
  clf:
    contact_axes: xyz
    heading_weight: 0.3
    heading_kp: 40
    # 13: with 12 the CLF-QP's heading stepping in place over HIL swung ±6° growing to ±12°
    # over 60 s; with 14 walking sideways over HIL it climbed to 15° and swung ±15° (16 and 20:
    # to 38° and 25°)
    heading_kd: 13
    # 1/ε = 20 rad/s, the TSC-QP's swing-foot rate: with the walker's 0.1 the CLF-QP fell over
    # HIL walking backward and sideways (docs/robots.md)
    epsilon: 0.05
    reference_kp2: 0.0           # the source's minimum-norm cost: the walker's output
    reference_kd2: 0.0           # reference is not tried on Bolt
  tsc:
    contact_axes: xyz
    heading_weight: 0.3
    heading_kp: 40
    heading_kd: 12
    # rows: COM height, torso roll, torso pitch, swing foot x, y, z
    kp2: [100, 100, 100, 400, 400, 400]
    kd2: [20, 20, 20, 40, 40, 40]
    output_weights: 1.0          # W = I: the walker's swing-height weight is not tried on Bolt
