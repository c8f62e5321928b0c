<!--
  RABBIT's world for the MuJoCo plant: the robot (robot.xml, which Pinocchio reads alone) on a
  ground plane, lit. The include comes first so that the robot's compiler, option and defaults
  apply here too: the ground takes its friction, solref and solimp from the robot's default geom.
  The ground collides with everything (contype 1, conaffinity 1); it is world geom 0, as before
  the split, so the compiled model and every rollout are the same.
-->
<mujoco model="rabbit">
  <include file="robot.xml"/>
  <worldbody>
    <light pos="0 -3 3" dir="0 1 -1"/>
    <geom name="ground" type="plane" size="50 2 0.1" contype="1" conaffinity="1" rgba="0.85 0.85 0.8 1"/>
  </worldbody>
</mujoco>
