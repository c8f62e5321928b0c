# ODRI Bolt: a 3D point-foot biped with a free-floating base and six actuators, HAA, HFE and
# KFE per leg (example-robot-data's bolt_description, as MJCF: see robot.xml).
name: bolt
parameter_set: example-robot-data bolt_description (ODRI Bolt, 1.254 kg)
model: robot.xml    # the robot alone (Pinocchio, and MuJoCo through the scene)
scene: scene.xml    # MuJoCo's plant: robot.xml on the ground
actuated_joints: [FL_HAA, FL_HFE, FL_KFE, FR_HAA, FR_HFE, FR_KFE]
contact_points: [FL_FOOT, FR_FOOT]
contact_geoms:
  FL_FOOT: [FL_FOOT]
  FR_FOOT: [FR_FOOT]
imu_frame: imu
feet: {left: FL_FOOT, right: FR_FOOT}
foot_ground_height_m: 0.016
# Held before the release: feet 0.10 m apart, 0.34 m below the base, and under the COM along x
# (HFE 0.8011, KFE -1.4678; with the knee at twice the hip's angle the feet stood 1.8 cm ahead
# of it, the first step went 0.10 m backward and turned the robot 4°). The first step starts
# on the left foot from this pose: the torso 0.05 m from it, about where the lateral period-2
# orbit of a 0.12 m step width passes mid-stance (0.047 m), so the first steps start near it.
standing_joint_positions_rad:
  {FL_HAA: -0.2169, FL_HFE: 0.8011, FL_KFE: -1.4678, FR_HAA: 0.2169, FR_HFE: 0.8011, FR_KFE: -1.4678}
fall_com_height_m: 0.2     # COM at 0.30 m walking
# The gantry scaled to 1.25 kg (25 rad/s on the base's position, as for the 32 kg walker); the
# walker's 2e3 N·m/rad on Bolt's 6e-3 kg·m² base would not integrate stably at 1 ms.
gantry: {stiffness_n_per_m: 780, damping_n_s_per_m: 78, stiffness_nm_per_rad: 10, damping_nm_s_per_rad: 0.5}
walk: walk.yaml   # the robot's walking defaults
