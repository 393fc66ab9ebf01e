<?xml version="1.0"?>
<!--
  Franka Emika Panda arm with a rigidly fixed Franka Hand - minimal kinematic
  + collision model for newtonapf.

  Kinematics: Franka's published modified (Craig) DH parameters
      joint   a [m]     d [m]    alpha [rad]
        1     0         0.333     0
        2     0         0         -pi/2
        3     0         0.316     pi/2
        4     0.0825    0         pi/2
        5    -0.0825    0.384    -pi/2
        6     0         0         pi/2
        7     0.088     0         pi/2
      flange  0         0.107     0
  written as URDF joint origins, so panda_link1..8 are exactly the DH frames
  (same frames as Franka's own description). At q = 0 the flange (panda_link8)
  is at (0.088, 0, 0.926) with its z axis pointing down.
  panda_hand: fixed to panda_link8, rotated -pi/4 about z (as in Franka's
  model); panda_hand_tcp: 0.1034 m further along the hand z axis.
  The fingers are not modelled as joints (nq = 7); the hand capsules cover
  fully open fingers.

  Limits (Franka datasheet): position
    q1 +-2.8973, q2 +-1.7628, q3 +-2.8973, q4 [-3.0718, -0.0698],
    q5 +-2.8973, q6 [-0.0175, 3.7525], q7 +-2.8973 rad;
  velocity 2.1750 (q1..q4), 2.6100 (q5..q7) rad/s; effort 87 / 12 N m.
  NOTE: q = 0 is outside the q4 and q6 limits (q4 must be <= -0.0698).

  Collision: the <cylinder> elements below are HAND-FITTED COVERS, NOT
  MANUFACTURER DATA. newtonapf reads a cylinder of length l and radius r as a
  CAPSULE whose segment is the cylinder axis (length l), i.e. it reaches r
  beyond each end of the cylinder. Sizes were chosen to enclose the link
  housings conservatively (a few cm margin), not to match the meshes.
  The base capsule (panda_link0) reaches 1 cm below the mounting plane z = 0;
  do not test the fixed base against the surface the robot stands on.
  No inertial data (kinematics and distances only).
-->
<robot name="panda">

  <link name="panda_link0">
    <!-- along x (base extends backwards to the connector), segment x = -0.10 .. 0 -->
    <collision name="panda_link0_capsule">
      <origin xyz="-0.05 0 0.075" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.085" length="0.10"/></geometry>
    </collision>
  </link>

  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.1750"/>
  </joint>

  <link name="panda_link1">
    <!-- vertical column below the shoulder, segment z = -0.20 .. -0.06 -->
    <collision name="panda_link1_capsule">
      <origin xyz="0 0 -0.13" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.14"/></geometry>
    </collision>
  </link>

  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.1750"/>
  </joint>

  <link name="panda_link2">
    <!-- shoulder housing along the joint-2 axis, segment z = -0.04 .. 0.04 -->
    <collision name="panda_link2_shoulder">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.08"/></geometry>
    </collision>
    <!-- lower upper-arm towards joint 3 (local -y), segment y = -0.117 .. 0 -->
    <collision name="panda_link2_arm">
      <origin xyz="0 -0.0585 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.117"/></geometry>
    </collision>
  </link>

  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.1750"/>
  </joint>

  <link name="panda_link3">
    <!-- upper arm, segment z = -0.19 .. -0.02 -->
    <collision name="panda_link3_arm">
      <origin xyz="0 0 -0.105" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.17"/></geometry>
    </collision>
    <!-- offset towards the elbow, segment x = 0 .. 0.0825 -->
    <collision name="panda_link3_offset">
      <origin xyz="0.04125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.07" length="0.0825"/></geometry>
    </collision>
  </link>

  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.1750"/>
  </joint>

  <link name="panda_link4">
    <!-- elbow housing along the joint-4 axis, segment z = -0.04 .. 0.04 -->
    <collision name="panda_link4_elbow">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.08"/></geometry>
    </collision>
    <!-- elbow to forearm foot: segment from (0,0,0) to (-0.0825, 0.091, 0) -->
    <collision name="panda_link4_bend">
      <origin xyz="-0.04125 0.0455 0" rpy="-1.5707963267948966 0 0.7364459481610216"/>
      <geometry><cylinder radius="0.07" length="0.12283"/></geometry>
    </collision>
  </link>

  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.6100"/>
  </joint>

  <link name="panda_link5">
    <!-- forearm body, segment z = -0.29 .. -0.12 -->
    <collision name="panda_link5_forearm">
      <origin xyz="0 0 -0.205" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.17"/></geometry>
    </collision>
    <!-- narrow upper forearm, offset in +y, segment z = -0.20 .. -0.03 -->
    <collision name="panda_link5_upper">
      <origin xyz="0 0.065 -0.115" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.17"/></geometry>
    </collision>
  </link>

  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.6100"/>
  </joint>

  <link name="panda_link6">
    <!-- wrist housing along the joint-6 axis, segment z = -0.07 .. 0.02 -->
    <collision name="panda_link6_wrist">
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.09"/></geometry>
    </collision>
    <!-- offset to the joint-7 axis, segment x = 0 .. 0.088 -->
    <collision name="panda_link6_offset">
      <origin xyz="0.044 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.065" length="0.088"/></geometry>
    </collision>
  </link>

  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.6100"/>
  </joint>

  <link name="panda_link7">
    <!-- joint-7 drive and flange, segment z = -0.06 .. 0.08 -->
    <collision name="panda_link7_capsule">
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.14"/></geometry>
    </collision>
  </link>

  <!-- flange -->
  <joint name="panda_joint8" type="fixed">
    <parent link="panda_link7"/>
    <child link="panda_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>

  <link name="panda_link8"/>

  <joint name="panda_hand_joint" type="fixed">
    <parent link="panda_link8"/>
    <child link="panda_hand"/>
    <origin xyz="0 0 0" rpy="0 0 -0.7853981633974483"/>
  </joint>

  <link name="panda_hand">
    <!-- gripper body across the hand y axis, segment y = -0.055 .. 0.055 -->
    <collision name="panda_hand_body">
      <origin xyz="0 0 0.035" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.11"/></geometry>
    </collision>
    <!-- open fingers, segment y = -0.05 .. 0.05 at z = 0.085 -->
    <collision name="panda_hand_fingers">
      <origin xyz="0 0 0.085" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.03" length="0.10"/></geometry>
    </collision>
  </link>

  <joint name="panda_hand_tcp_joint" type="fixed">
    <parent link="panda_hand"/>
    <child link="panda_hand_tcp"/>
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
  </joint>

  <link name="panda_hand_tcp"/>

</robot>
