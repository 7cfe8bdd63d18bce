<?xml version="1.0"?>
<!--
  Robotiq 3-Finger Adaptive Gripper for TriGrasp: simple box collision shapes, masses, ranges
  and finger bases from SPEC section 3 (public URDF layout, thesis eqs. 4.4.1-4.4.3).

  Palm frame (link "palm"), the public URDF convention:
    +y  approach direction (palm normal, from the palm towards the object)
    +x  towards finger A (the thumb); fingers B and C sit at -x
    +z  towards finger B (C is on the -z side)
  Finger bases on the palm face y = 21.4 mm: A (+45.5, 21.4, 0) mm, B (-45.5, 21.4, +36) mm,
  C (-45.5, 21.4, -36) mm. Joint 1 lies 20 mm above the base along +y.

  Mounting: the coupling face is the palm's back face y = -55 mm ("tool0" mount point, link
  "palm_mount"); the flange z axis is the palm +y axis. The tool point ("tcp") is 150 mm from
  the mount along +y, at palm (0, 95, 0) mm, between the middle phalanges of the open hand:
  the arm module's default tool transform (0.276 m past the wrist centre = 0.150 m past the
  flange) lands on it.

  Joint angles are the thesis's theta1..3 (zero open/straight, positive closing). At theta = 0
  each finger is splayed 18 deg outwards (the fixed rotation in joint 1's origin), which opens
  the fingertips to about 158 mm between their inner faces (Robotiq: 155 mm aperture).
  Scissor joints turn B by +angle about +y and C by +angle about -y: positive turns them
  towards each other (pinch, +11 deg), negative spreads them (wide, -16.5 deg).
-->
<robot name="robotiq3f">
  <link name="palm">
    <inertial><origin xyz="0.00000 -0.01680 0.00000"/><mass value="1.726"/><inertia ixx="2.9107e-03" ixy="0" ixz="0" iyy="4.8903e-03" iyz="0" izz="3.6587e-03"/></inertial>
    <collision><origin xyz="0.00000 -0.01680 0.00000"/><geometry><box size="0.1400 0.0764 0.1200"/></geometry></collision>
  </link>
  <link name="palm_mount">
  </link>
  <link name="tcp">
  </link>
  <joint name="palm_mount_joint" type="fixed">
    <parent link="palm"/><child link="palm_mount"/>
    <origin xyz="0.0000 -0.0550 0.0000" rpy="-1.5707963268 0.0000000000 0.0000000000"/>
  </joint>
  <joint name="tcp_joint" type="fixed">
    <parent link="palm"/><child link="tcp"/>
    <origin xyz="0.0000 0.0950 0.0000" rpy="-1.5707963268 0.0000000000 0.0000000000"/>
  </joint>
  <link name="finger_a_base"><collision><origin xyz="0 0.0100 0"/><geometry><box size="0.018 0.0200 0.022"/></geometry></collision></link>
  <joint name="palm_finger_a_joint" type="fixed">
    <parent link="palm"/><child link="finger_a_base"/>
    <origin xyz="0.0455 0.0214 0.0000" rpy="0.0000000000 0.0000000000 0.0000000000"/>
  </joint>
  <link name="finger_a_link_1">
    <inertial><origin xyz="0.00000 0.02850 0.00000"/><mass value="0.126"/><inertia ixx="3.9197e-05" ixy="0" ixz="0" iyy="8.4840e-06" iyz="0" izz="3.7516e-05"/></inertial>
    <collision><origin xyz="0.00000 0.02850 0.00000"/><geometry><box size="0.0180 0.0570 0.0220"/></geometry></collision>
  </link>
  <joint name="finger_a_joint_1" type="revolute">
    <parent link="finger_a_base"/><child link="finger_a_link_1"/>
    <origin xyz="0.0000 0.0200 0.0000" rpy="0.0000000000 0.0000000000 -0.3141592654"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0000000000" upper="1.1693705988" effort="10.0" velocity="3.0"/>
  </joint>
  <link name="finger_a_link_2">
    <inertial><origin xyz="0.00000 0.01950 0.00000"/><mass value="0.06"/><inertia ixx="1.0025e-05" ixy="0" ixz="0" iyy="4.0400e-06" iyz="0" izz="9.2250e-06"/></inertial>
    <collision><origin xyz="0.00000 0.01950 0.00000"/><geometry><box size="0.0180 0.0390 0.0220"/></geometry></collision>
  </link>
  <joint name="finger_a_joint_2" type="revolute">
    <parent link="finger_a_link_1"/><child link="finger_a_link_2"/>
    <origin xyz="0.0000 0.0570 0.0000" rpy="0.0000000000 0.0000000000 0.0000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0000000000" upper="1.5707963268" effort="10.0" velocity="3.0"/>
  </joint>
  <link name="finger_a_link_3">
    <inertial><origin xyz="0.00000 0.02000 0.00000"/><mass value="0.024"/><inertia ixx="4.1680e-06" ixy="0" ixz="0" iyy="1.6160e-06" iyz="0" izz="3.8480e-06"/></inertial>
    <collision><origin xyz="0.00000 0.02000 0.00000"/><geometry><box size="0.0180 0.0400 0.0220"/></geometry></collision>
  </link>
  <joint name="finger_a_joint_3" type="revolute">
    <parent link="finger_a_link_2"/><child link="finger_a_link_3"/>
    <origin xyz="0.0000 0.0390 0.0000" rpy="0.0000000000 0.0000000000 0.0000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.9599310886" upper="0.7504915784" effort="10.0" velocity="3.0"/>
  </joint>
  <link name="finger_b_base"><collision><origin xyz="0 0.0100 0"/><geometry><box size="0.018 0.0200 0.022"/></geometry></collision></link>
  <joint name="palm_finger_b_joint" type="revolute">
    <parent link="palm"/><child link="finger_b_base"/>
    <origin xyz="-0.0455 0.0214 0.0360" rpy="0.0000000000 3.1415926536 0.0000000000"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2879793266" upper="0.1919862177" effort="2.0" velocity="1.0"/>
  </joint>
  <link name="finger_b_link_1">
    <inertial><origin xyz="0.00000 0.02850 0.00000"/><mass value="0.126"/><inertia ixx="3.9197e-05" ixy="0" ixz="0" iyy="8.4840e-06" iyz="0" izz="3.7516e-05"/></inertial>
    <collision><origin xyz="0.00000 0.02850 0.00000"/><geometry><box size="0.0180 0.0570 0.0220"/></geometry></collision>
  </link>
  <joint name="finger_b_joint_1" type="revolute">
    <parent link="finger_b_base"/><child link="finger_b_link_1"/>
    <origin xyz="0.0000 0.0200 0.0000" rpy="0.0000000000 0.0000000000 -0.3141592654"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0000000000" upper="1.1693705988" effort="10.0" velocity="3.0"/>
  </joint>
  <link name="finger_b_link_2">
    <inertial><origin xyz="0.00000 0.01950 0.00000"/><mass value="0.06"/><inertia ixx="1.0025e-05" ixy="0" ixz="0" iyy="4.0400e-06" iyz="0" izz="9.2250e-06"/></inertial>
    <collision><origin xyz="0.00000 0.01950 0.00000"/><geometry><box size="0.0180 0.0390 0.0220"/></geometry></collision>
  </link>
  <joint name="finger_b_joint_2" type="revolute">
    <parent link="finger_b_link_1"/><child link="finger_b_link_2"/>
    <origin xyz="0.0000 0.0570 0.0000" rpy="0.0000000000 0.0000000000 0.0000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0000000000" upper="1.5707963268" effort="10.0" velocity="3.0"/>
  </joint>
  <link name="finger_b_link_3">
    <inertial><origin xyz="0.00000 0.02000 0.00000"/><mass value="0.024"/><inertia ixx="4.1680e-06" ixy="0" ixz="0" iyy="1.6160e-06" iyz="0" izz="3.8480e-06"/></inertial>
    <collision><origin xyz="0.00000 0.02000 0.00000"/><geometry><box size="0.0180 0.0400 0.0220"/></geometry></collision>
  </link>
  <joint name="finger_b_joint_3" type="revolute">
    <parent link="finger_b_link_2"/><child link="finger_b_link_3"/>
    <origin xyz="0.0000 0.0390 0.0000" rpy="0.0000000000 0.0000000000 0.0000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.9599310886" upper="0.7504915784" effort="10.0" velocity="3.0"/>
  </joint>
  <link name="finger_c_base"><collision><origin xyz="0 0.0100 0"/><geometry><box size="0.018 0.0200 0.022"/></geometry></collision></link>
  <joint name="palm_finger_c_joint" type="revolute">
    <parent link="palm"/><child link="finger_c_base"/>
    <origin xyz="-0.0455 0.0214 -0.0360" rpy="0.0000000000 3.1415926536 0.0000000000"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.2879793266" upper="0.1919862177" effort="2.0" velocity="1.0"/>
  </joint>
  <link name="finger_c_link_1">
    <inertial><origin xyz="0.00000 0.02850 0.00000"/><mass value="0.126"/><inertia ixx="3.9197e-05" ixy="0" ixz="0" iyy="8.4840e-06" iyz="0" izz="3.7516e-05"/></inertial>
    <collision><origin xyz="0.00000 0.02850 0.00000"/><geometry><box size="0.0180 0.0570 0.0220"/></geometry></collision>
  </link>
  <joint name="finger_c_joint_1" type="revolute">
    <parent link="finger_c_base"/><child link="finger_c_link_1"/>
    <origin xyz="0.0000 0.0200 0.0000" rpy="0.0000000000 0.0000000000 -0.3141592654"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0000000000" upper="1.1693705988" effort="10.0" velocity="3.0"/>
  </joint>
  <link name="finger_c_link_2">
    <inertial><origin xyz="0.00000 0.01950 0.00000"/><mass value="0.06"/><inertia ixx="1.0025e-05" ixy="0" ixz="0" iyy="4.0400e-06" iyz="0" izz="9.2250e-06"/></inertial>
    <collision><origin xyz="0.00000 0.01950 0.00000"/><geometry><box size="0.0180 0.0390 0.0220"/></geometry></collision>
  </link>
  <joint name="finger_c_joint_2" type="revolute">
    <parent link="finger_c_link_1"/><child link="finger_c_link_2"/>
    <origin xyz="0.0000 0.0570 0.0000" rpy="0.0000000000 0.0000000000 0.0000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0000000000" upper="1.5707963268" effort="10.0" velocity="3.0"/>
  </joint>
  <link name="finger_c_link_3">
    <inertial><origin xyz="0.00000 0.02000 0.00000"/><mass value="0.024"/><inertia ixx="4.1680e-06" ixy="0" ixz="0" iyy="1.6160e-06" iyz="0" izz="3.8480e-06"/></inertial>
    <collision><origin xyz="0.00000 0.02000 0.00000"/><geometry><box size="0.0180 0.0400 0.0220"/></geometry></collision>
  </link>
  <joint name="finger_c_joint_3" type="revolute">
    <parent link="finger_c_link_2"/><child link="finger_c_link_3"/>
    <origin xyz="0.0000 0.0390 0.0000" rpy="0.0000000000 0.0000000000 0.0000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.9599310886" upper="0.7504915784" effort="10.0" velocity="3.0"/>
  </joint>
</robot>
