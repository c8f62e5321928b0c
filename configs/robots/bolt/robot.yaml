# ODRI Bolt: a 3D point-foot biped with a free-flyer base, 6 actuators (from example-robot-data).
# Kept to prove that the model path is not specific to the planar five-link walker.
name: bolt
parameter_set: example-robot-data bolt_description (ODRI)
model: example-robot-data:bolt_description/robots/bolt.urdf
add_free_flyer: true
actuated_joints: [FL_HAA, FL_HFE, FL_KFE, FR_HAA, FR_HFE, FR_KFE]
contact_points: [FL_FOOT, FR_FOOT]
imu_frame: base_link
feet: {left: FL_FOOT, right: FR_FOOT}
