<!--
  The five-link planar walker RABBIT, the robot alone: Pinocchio (controller model) reads this
  file; MuJoCo (plant) reads scene.xml, which includes it and adds the ground and a light.
  Parameter set: "FROST five_link_walker / SimRabbit" (Westervelt et al. 2007), see
  shared/reference/rabbit.md: torso 12 kg, femurs 6.8 kg, tibias 3.2 kg, total 32 kg.
  Planar floating base: slide x, slide z, hinge pitch on the torso (origin at the hip).
  Hips and knees carry the 50:1 actuator's reflected rotor inertia 50^2 * 3.32e-4 = 0.83 kg m^2
  as joint armature. Point feet: a 1 cm sphere at the tibia's end (site *_foot at its centre).
  Joint angles: hip = femur relative to torso, knee = tibia relative to femur, both about +y;
  zero is the straight leg under the hip.
  Out-of-plane inertias (Ixx, Izz) are set equal to Iyy; they do not enter the planar dynamics.
-->
<mujoco model="rabbit">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="implicitfast"/>
  <default>
    <joint damping="0" armature="0"/>
    <!-- robot geoms collide with the ground only (contype 1, conaffinity 0; scene.xml) -->
    <geom contype="1" conaffinity="0" friction="0.8 0.005 0.0001" solref="0.004 1" solimp="0.9 0.95 0.001"/>
    <default class="link">
      <geom type="capsule" size="0.03" rgba="0.6 0.6 0.7 1"/>
    </default>
  </default>
  <worldbody>
    <body name="torso" pos="0 0 0.8">
      <joint name="base_x" type="slide" axis="1 0 0"/>
      <joint name="base_z" type="slide" axis="0 0 1"/>
      <joint name="base_pitch" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0.24" mass="12.0" diaginertia="1.33 1.33 1.33"/>
      <geom name="torso" class="link" fromto="0 0 0 0 0 0.625"/>
      <site name="imu" pos="0 0 0.24" size="0.02"/>
      <body name="left_femur">
        <joint name="left_hip" type="hinge" axis="0 1 0" armature="0.83"/>
        <inertial pos="0 0 -0.11" mass="6.8" diaginertia="0.47 0.47 0.47"/>
        <geom name="left_femur" class="link" fromto="0 0 0 0 0 -0.4"/>
        <body name="left_tibia" pos="0 0 -0.4">
          <joint name="left_knee" type="hinge" axis="0 1 0" armature="0.83"/>
          <inertial pos="0 0 -0.24" mass="3.2" diaginertia="0.2 0.2 0.2"/>
          <geom name="left_tibia" class="link" fromto="0 0 0 0 0 -0.36"/>
          <geom name="left_foot" type="sphere" pos="0 0 -0.4" size="0.01" rgba="0.2 0.2 0.2 1"/>
          <site name="left_foot" pos="0 0 -0.4" size="0.011"/>
        </body>
      </body>
      <body name="right_femur">
        <joint name="right_hip" type="hinge" axis="0 1 0" armature="0.83"/>
        <inertial pos="0 0 -0.11" mass="6.8" diaginertia="0.47 0.47 0.47"/>
        <geom name="right_femur" class="link" fromto="0 0 0 0 0 -0.4"/>
        <body name="right_tibia" pos="0 0 -0.4">
          <joint name="right_knee" type="hinge" axis="0 1 0" armature="0.83"/>
          <inertial pos="0 0 -0.24" mass="3.2" diaginertia="0.2 0.2 0.2"/>
          <geom name="right_tibia" class="link" fromto="0 0 0 0 0 -0.36"/>
          <geom name="right_foot" type="sphere" pos="0 0 -0.4" size="0.01" rgba="0.2 0.2 0.2 1"/>
          <site name="right_foot" pos="0 0 -0.4" size="0.011"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="left_hip" joint="left_hip" gear="1"/>
    <motor name="left_knee" joint="left_knee" gear="1"/>
    <motor name="right_hip" joint="right_hip" gear="1"/>
    <motor name="right_knee" joint="right_knee" gear="1"/>
  </actuator>
  <sensor>
    <framequat name="imu_orientation" objtype="site" objname="imu"/>
    <gyro name="imu_angular_velocity" site="imu"/>
    <accelerometer name="imu_acceleration" site="imu"/>
  </sensor>
</mujoco>
