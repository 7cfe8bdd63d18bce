<?xml version="1.0"?>
<!--
  KUKA LBR iiwa 14 R820 for TriGrasp.

  Kinematics: the joint frames follow the Denavit-Hartenberg convention of SPEC section 2,
  T_i = Rz(q_i) Tz(d_i) Rx(alpha_i) with a_i = 0, d_bs = 0.360, d_se = 0.420, d_ew = 0.400 and
  the flange 0.126 m past the wrist centre. The zero position and the positive direction of
  every joint are those of the DH model (grasp_core::arm::ArmModel), so forward kinematics
  through this file equals ArmModel::flange_pose to rounding (about 1e-15 m).

  Each link frame is the DH frame i-1 rotated by q_i about its z axis (the joint axis) and
  shifted along that axis. Because a translation along a revolute axis commutes with the
  rotation about it, each DH offset d_i can be split between two consecutive joint origins
  without changing the kinematics; the splits put the joint origins at the physical joint
  positions of public iiwa 14 descriptions:
    d_bs = 0.1575 (base to A1) + 0.2025 (A1 to A2, shoulder centre)
    d_se = 0.2045 (A2 to A3)   + 0.2155 (A3 to A4, elbow centre)
    d_ew = 0.1845 (A4 to A5)   + 0.2155 (A5 to A6, wrist centre)
    d_7  = 0.081  (A6 to A7)   + 0.045  (A7 to the flange)
  A URDF origin is Trans(xyz) * Rot(rpy) with rpy fixed-axis roll-pitch-yaw,
  R = Rz(yaw) Ry(pitch) Rx(roll); here only roll is used and equals the DH twist alpha_{i-1}
  of the previous row, the shift along the rotated z axis being written in the parent frame
  (Rx(+pi/2) maps z to -y, Rx(-pi/2) maps z to +y). All joint axes are the local z axis.

  Limits from SPEC section 2 in SI units: positions (rad) A1 +-170, A2 +-120, A3 +-170,
  A4 +-120, A5 +-170, A6 +-120, A7 +-175 deg; velocities (rad/s) 85, 85, 100, 75, 130, 135,
  135 deg/s; efforts 320, 320, 176, 176, 110, 40, 40 N m. The numbers are written with 17
  significant digits so that they parse to the same float64 as degrees * (pi / 180).

  Inertials: APPROXIMATE. Masses 5, 4, 4, 3, 2.7, 1.7, 1.8, 0.3 kg (links 0..7) are those of
  public iiwa 14 URDFs; the centres of mass and the diagonal inertias are adapted from the same
  public data to these link frames and are placeholders to be refined by the physics work.

  Geometry: simple cylinders along each link body and spheres at the shoulder, elbow and
  wrist centres, roughly the size of the real arm (link radius 0.06 to 0.07 m); no meshes.
-->
<robot name="iiwa14">
  <material name="kuka_grey">
    <color rgba="0.75 0.75 0.75 1.0"/>
  </material>
  <material name="kuka_orange">
    <color rgba="1.0 0.42 0.04 1.0"/>
  </material>

  <!-- Base: the robot base frame of the DH model; A1 sits 0.1575 m above it. -->
  <link name="iiwa_link_0">
    <inertial>
      <origin xyz="-0.1 0 0.07" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.07875" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.07" length="0.1575"/>
      </geometry>
      <material name="kuka_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.07875" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.07" length="0.1575"/>
      </geometry>
    </collision>
  </link>

  <!-- A1: DH row 1 (d_bs, alpha = -pi/2), first part of d_bs. -->
  <joint name="iiwa_joint_1" type="revolute">
    <parent link="iiwa_link_0"/>
    <child link="iiwa_link_1"/>
    <origin xyz="0 0 0.1575" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="320" velocity="1.4835298641951802"/>
  </joint>

  <!-- Link 1 runs up along A1 to the shoulder centre. -->
  <link name="iiwa_link_1">
    <inertial>
      <origin xyz="0 -0.03 0.12" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.09" iyz="0" izz="0.02"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.10125" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.07" length="0.2025"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.10125" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.07" length="0.2025"/>
      </geometry>
    </collision>
  </link>

  <!-- A2: rest of d_bs along A1, then the twist alpha_1 = -pi/2. -->
  <joint name="iiwa_joint_2" type="revolute">
    <parent link="iiwa_link_1"/>
    <child link="iiwa_link_2"/>
    <origin xyz="0 0 0.2025" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="320" velocity="1.4835298641951802"/>
  </joint>

  <!-- Link 2: frame at the shoulder centre; the upper arm runs along -y towards A3. -->
  <link name="iiwa_link_2">
    <inertial>
      <origin xyz="0 -0.059 0.042" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.018" iyz="0" izz="0.044"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.07"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <visual>
      <origin xyz="0 -0.10225 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.07" length="0.2045"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.07"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.10225 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.07" length="0.2045"/>
      </geometry>
    </collision>
  </link>

  <!-- A3: twist alpha_2 = +pi/2, then the first part of d_se along the new z (parent -y). -->
  <joint name="iiwa_joint_3" type="revolute">
    <parent link="iiwa_link_2"/>
    <child link="iiwa_link_3"/>
    <origin xyz="0 -0.2045 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="176" velocity="1.7453292519943295"/>
  </joint>

  <!-- Link 3 runs along A3 to the elbow centre. -->
  <link name="iiwa_link_3">
    <inertial>
      <origin xyz="0 0.03 0.13" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.08" ixy="0" ixz="0" iyy="0.075" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.10775" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.07" length="0.2155"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.10775" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.07" length="0.2155"/>
      </geometry>
    </collision>
  </link>

  <!-- A4: rest of d_se along A3, then the twist alpha_3 = +pi/2. -->
  <joint name="iiwa_joint_4" type="revolute">
    <parent link="iiwa_link_3"/>
    <child link="iiwa_link_4"/>
    <origin xyz="0 0 0.2155" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="176" velocity="1.3089969389957472"/>
  </joint>

  <!-- Link 4: frame at the elbow centre; the forearm runs along +y towards A5. -->
  <link name="iiwa_link_4">
    <inertial>
      <origin xyz="0 0.067 0.034" rpy="0 0 0"/>
      <mass value="2.7"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.029"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.07"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0.09225 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.065" length="0.1845"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.07"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0.09225 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.065" length="0.1845"/>
      </geometry>
    </collision>
  </link>

  <!-- A5: twist alpha_4 = -pi/2, then the first part of d_ew along the new z (parent +y). -->
  <joint name="iiwa_joint_5" type="revolute">
    <parent link="iiwa_link_4"/>
    <child link="iiwa_link_5"/>
    <origin xyz="0 0.1845 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="110" velocity="2.2689280275926285"/>
  </joint>

  <!-- Link 5 runs along A5 to the wrist centre. -->
  <link name="iiwa_link_5">
    <inertial>
      <origin xyz="0 0.021 0.076" rpy="0 0 0"/>
      <mass value="1.7"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.018" iyz="0" izz="0.005"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.10775" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.065" length="0.2155"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.10775" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.065" length="0.2155"/>
      </geometry>
    </collision>
  </link>

  <!-- A6: rest of d_ew along A5, then the twist alpha_5 = -pi/2. -->
  <joint name="iiwa_joint_6" type="revolute">
    <parent link="iiwa_link_5"/>
    <child link="iiwa_link_6"/>
    <origin xyz="0 0 0.2155" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="40" velocity="2.356194490192345"/>
  </joint>

  <!-- Link 6: frame at the wrist centre; the wrist runs along -y towards A7. -->
  <link name="iiwa_link_6">
    <inertial>
      <origin xyz="0 -0.0006 0.0004" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.0036" iyz="0" izz="0.0047"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <visual>
      <origin xyz="0 -0.0405 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.081"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.0405 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.081"/>
      </geometry>
    </collision>
  </link>

  <!-- A7: twist alpha_6 = +pi/2, then the first part of d_7 along the new z (parent -y). -->
  <joint name="iiwa_joint_7" type="revolute">
    <parent link="iiwa_link_6"/>
    <child link="iiwa_link_7"/>
    <origin xyz="0 -0.081 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543261909900767" upper="3.0543261909900767" effort="40" velocity="2.356194490192345"/>
  </joint>

  <!-- Link 7: the last rotating body, up to the media flange. -->
  <link name="iiwa_link_7">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0225" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.05" length="0.045"/>
      </geometry>
      <material name="kuka_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0225" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.05" length="0.045"/>
      </geometry>
    </collision>
  </link>

  <!-- Flange: rest of d_7 along A7 (DH alpha_7 = 0), 0.126 m past the wrist centre. -->
  <joint name="iiwa_joint_flange" type="fixed">
    <parent link="iiwa_link_7"/>
    <child link="iiwa_link_flange"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
  </joint>

  <!-- The flange frame equals DH frame 7; the tool transform is applied on top of it in code. -->
  <link name="iiwa_link_flange"/>
</robot>
