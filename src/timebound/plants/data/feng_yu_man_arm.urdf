<?xml version="1.0"?>
<!--
  Feng-Yu-Man planar two-link arm, as used by Zhao et al. (seed 004; spec-004 §9.3), written
  for timebound from the closed-form model in timebound.plants.two_link (not copied from any
  other robot description).

  Model: point masses m1 = 0.5 kg and m2 = 1.5 kg at the link ends, link lengths
  r1 = 1.0 m and r2 = 0.8 m, no link inertia about the centres of mass, rotor inertias
  J1 = J2 = 5 kg m^2 that add to M_ii only.

  Geometry: the arm moves in the x-z plane of the base frame, gravity along -z (give
  g = 9.8 m/s^2 to the loader: URDF does not store gravity). Both joint axes are -y, so
  q_i > 0 lifts link i from the horizontal towards +z: joint angles are measured from the
  horizontal exactly as in the closed-form model (q1 absolute, q2 relative to link 1).

  Rotors: URDF has no element for a rotor inertia reflected through a gearbox. A rotor
  modelled as an extra link would add gyroscopic coupling to off-diagonal entries of M,
  which the closed-form model does not have; the closed form is the "armature" model
  (the infinite-gear-ratio limit, Spong's reduced model), J_i on M_ii only. It is stored
  in the extension element <timebound:armature value="J"/> (namespace urn:timebound:urdf),
  which other URDF readers (urdfdom, Pinocchio) ignore; Pinocchio's Model.armature and
  MuJoCo's joint armature are the same quantity.
-->
<robot name="feng_yu_man_arm" xmlns:timebound="urn:timebound:urdf">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.8 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="tip"/>
  <joint name="joint1" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <timebound:armature value="5.0"/>
  </joint>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <timebound:armature value="5.0"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>
</robot>
