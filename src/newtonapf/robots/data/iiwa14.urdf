<?xml version="1.0"?>
<!--
  KUKA LBR iiwa 14 R820 - minimal kinematic + collision model for newtonapf.

  Kinematics: KUKA's published dimensions (all lengths in m, at q = 0 the arm
  stands straight up along +z):
    base -> axis A2 : 0.360   (A1 drive interface at 0.1575)
    A2   -> axis A4 : 0.420   (A3 drive interface 0.2045 above A2)
    A4   -> axis A6 : 0.400   (A5 drive interface 0.1845 above A4)
    A6   -> flange  : 0.126   (A7 drive interface 0.081 above A6)
  so the flange sits at z = 1.306 for q = 0.
  Joint axes at q = 0 (world): A1 +z, A2 +y, A3 +z, A4 -y, A5 +z, A6 +y, A7 +z,
  i.e. the same positive senses as KUKA / iiwa_stack / Drake.

  Frame convention of this file: every link frame is parallel to the base frame
  at q = 0 (all joint origins are pure translations; the joint axis is given by
  <axis>). Origins of iiwa_link_N coincide with those of the common iiwa_stack /
  Drake models; iiwa_link_0, _1, _3, _7 and iiwa_link_ee also have the same
  orientation, iiwa_link_2, _4, _5, _6 differ in orientation only.
  iiwa_link_ee is the mechanical flange: z along the tool axis, same
  orientation as iiwa_link_7.

  Limits: position +-170, +-120, +-170, +-120, +-170, +-120, +-175 deg;
  velocity 85, 85, 100, 75, 130, 135, 135 deg/s; effort = max torque (N m).

  Collision: the <cylinder> elements below are HAND-FITTED COVERS, NOT
  MANUFACTURER DATA. newtonapf reads a cylinder of length l and radius r as a
  CAPSULE whose segment is the cylinder axis (length l), i.e. it reaches r
  beyond each end of the cylinder. Sizes were chosen to enclose the link
  housings conservatively (a few cm margin), not to match the meshes.
  The base capsule (iiwa_link_0) reaches 4 cm below the mounting plane z = 0;
  do not test the fixed base against the surface the robot stands on.
  No inertial data (kinematics and distances only).
-->
<robot name="iiwa14">

  <link name="iiwa_link_0">
    <collision name="iiwa_link_0_capsule">
      <origin xyz="-0.015 0 0.10" rpy="0 0 0"/>
      <geometry><cylinder radius="0.13" length="0.02"/></geometry>
    </collision>
  </link>

  <joint name="iiwa_joint_1" type="revolute">
    <parent link="iiwa_link_0"/>
    <child link="iiwa_link_1"/>
    <origin xyz="0 0 0.1575" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" effort="320" velocity="1.4835298642"/>
  </joint>

  <link name="iiwa_link_1">
    <!-- segment z = 0.0425 .. 0.2025 (ends on the A2 axis) -->
    <collision name="iiwa_link_1_capsule">
      <origin xyz="0 -0.01 0.1225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.105" length="0.16"/></geometry>
    </collision>
  </link>

  <joint name="iiwa_joint_2" type="revolute">
    <parent link="iiwa_link_1"/>
    <child link="iiwa_link_2"/>
    <origin xyz="0 0 0.2025" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951024" upper="2.0943951024" effort="320" velocity="1.4835298642"/>
  </joint>

  <link name="iiwa_link_2">
    <!-- segment z = 0 .. 0.16, starts on the A2 axis -->
    <collision name="iiwa_link_2_capsule">
      <origin xyz="0 0.03 0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.105" length="0.16"/></geometry>
    </collision>
  </link>

  <joint name="iiwa_joint_3" type="revolute">
    <parent link="iiwa_link_2"/>
    <child link="iiwa_link_3"/>
    <origin xyz="0 0 0.2045" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" effort="176" velocity="1.7453292520"/>
  </joint>

  <link name="iiwa_link_3">
    <!-- segment z = 0.0455 .. 0.2155 (ends on the A4 axis) -->
    <collision name="iiwa_link_3_capsule">
      <origin xyz="0 0.02 0.1305" rpy="0 0 0"/>
      <geometry><cylinder radius="0.095" length="0.17"/></geometry>
    </collision>
  </link>

  <joint name="iiwa_joint_4" type="revolute">
    <parent link="iiwa_link_3"/>
    <child link="iiwa_link_4"/>
    <origin xyz="0 0 0.2155" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0943951024" upper="2.0943951024" effort="176" velocity="1.3089969390"/>
  </joint>

  <link name="iiwa_link_4">
    <!-- segment z = 0 .. 0.15, starts on the A4 axis -->
    <collision name="iiwa_link_4_capsule">
      <origin xyz="0 -0.02 0.075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.095" length="0.15"/></geometry>
    </collision>
  </link>

  <joint name="iiwa_joint_5" type="revolute">
    <parent link="iiwa_link_4"/>
    <child link="iiwa_link_5"/>
    <origin xyz="0 0 0.1845" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" effort="110" velocity="2.2689280276"/>
  </joint>

  <link name="iiwa_link_5">
    <!-- segment z = 0.0355 .. 0.2155 (ends on the A6 axis) -->
    <collision name="iiwa_link_5_capsule">
      <origin xyz="0 0 0.1255" rpy="0 0 0"/>
      <geometry><cylinder radius="0.085" length="0.18"/></geometry>
    </collision>
  </link>

  <joint name="iiwa_joint_6" type="revolute">
    <parent link="iiwa_link_5"/>
    <child link="iiwa_link_6"/>
    <origin xyz="0 0 0.2155" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951024" upper="2.0943951024" effort="40" velocity="2.3561944902"/>
  </joint>

  <link name="iiwa_link_6">
    <!-- segment z = 0 .. 0.05, starts on the A6 axis -->
    <collision name="iiwa_link_6_capsule">
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.05"/></geometry>
    </collision>
  </link>

  <joint name="iiwa_joint_7" type="revolute">
    <parent link="iiwa_link_6"/>
    <child link="iiwa_link_7"/>
    <origin xyz="0 0 0.081" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543261910" upper="3.0543261910" effort="40" velocity="2.3561944902"/>
  </joint>

  <link name="iiwa_link_7">
    <!-- segment z = 0 .. 0.01; reaches 0.02 beyond the flange face -->
    <collision name="iiwa_link_7_capsule">
      <origin xyz="0 0 0.005" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.01"/></geometry>
    </collision>
  </link>

  <!-- mechanical flange (tool mounting face), 0.126 m above the A6 axis -->
  <joint name="iiwa_joint_ee" type="fixed">
    <parent link="iiwa_link_7"/>
    <child link="iiwa_link_ee"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
  </joint>

  <link name="iiwa_link_ee"/>

</robot>
