<?xml version="1.0"?>
<!-- quadvtc: the paper's STP5425-servo quadruped (L1 = 43.9 mm, L2 = L3 = 110 mm).
     Masses, inertias and body size are assumptions documented in docs/robot.md.
     Angles of every joint follow the paper's convention (positive side swing = outward,
     positive hip = foot backward, knee <= 0 = knee behind the foot); right legs are mirror images,
     hence their side-swing axis is -x. -->
<robot name="quadvtc">
  <material name="body_grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="servo_black"><color rgba="0.12 0.12 0.14 1"/></material>
  <material name="link_orange"><color rgba="0.93 0.52 0.16 1"/></material>
  <material name="foot_rubber"><color rgba="0.15 0.15 0.15 1"/></material>

  <!-- Body: electronics, battery and the 12 servos' share; CoM 10 mm behind the geometric centre (paper 2.1). -->
  <link name="base_link">
    <inertial>
      <origin xyz="-0.010 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1.0400e-03" ixy="0" ixz="0" iyy="5.8400e-03" iyz="0" izz="6.4700e-03"/>
    </inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.26 0.10 0.05"/></geometry><material name="body_grey"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.26 0.10 0.05"/></geometry></collision>
  </link>
  <!-- An IMU frame, as real robots carry: a fixed extra link the loader must tolerate. -->
  <link name="imu_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="1.0000e-07" ixy="0" ixz="0" iyy="1.0000e-07" iyz="0" izz="1.0000e-07"/>
    </inertial>
  </link>
  <joint name="imu_joint" type="fixed">
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="imu_link"/>
  </joint>

  <!-- lf: front left leg -->
  <joint name="lf_side_swing" type="revolute">
    <origin xyz="0.100 0.050 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="lf_side_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.785398" upper="1.570796" effort="2.4" velocity="10"/>
  </joint>
  <link name="lf_side_link">
    <inertial>
      <origin xyz="0 0.022 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="1.6700e-05" ixy="0" ixz="0" iyy="1.6700e-05" iyz="0" izz="2.1300e-05"/>
    </inertial>
    <visual><origin xyz="0 0.022 0" rpy="0 0 0"/><geometry><box size="0.04 0.044 0.03"/></geometry><material name="servo_black"/></visual>
  </link>
  <joint name="lf_hip" type="revolute">
    <origin xyz="0 0.0439 0" rpy="0 0 0"/>
    <parent link="lf_side_link"/>
    <child link="lf_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.047198" upper="2.094395" effort="2.4" velocity="10"/>
  </joint>
  <link name="lf_thigh">
    <inertial>
      <origin xyz="0 0 -0.040" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.0440e-04" ixy="0" ixz="0" iyy="1.0440e-04" iyz="0" izz="7.2000e-06"/>
    </inertial>
    <visual><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.11"/></geometry><material name="link_orange"/></visual>
    <collision><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.11"/></geometry></collision>
  </link>
  <joint name="lf_knee" type="revolute">
    <origin xyz="0 0 -0.110" rpy="0 0 0"/>
    <parent link="lf_thigh"/>
    <child link="lf_shank"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.570796" upper="1.221730" effort="2.4" velocity="10"/>
  </joint>
  <link name="lf_shank">
    <inertial>
      <origin xyz="0 0 -0.055" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="3.0700e-05" ixy="0" ixz="0" iyy="3.0700e-05" iyz="0" izz="9.6000e-07"/>
    </inertial>
    <visual><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.008" length="0.11"/></geometry><material name="link_orange"/></visual>
    <collision><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.008" length="0.11"/></geometry></collision>
  </link>
  <joint name="lf_foot_fixed" type="fixed">
    <origin xyz="0 0 -0.110" rpy="0 0 0"/>
    <parent link="lf_shank"/>
    <child link="lf_foot"/>
  </joint>
  <link name="lf_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="5.7600e-07" ixy="0" ixz="0" iyy="5.7600e-07" iyz="0" izz="5.7600e-07"/>
    </inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.012"/></geometry><material name="foot_rubber"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.012"/></geometry></collision>
  </link>

  <!-- rf: front right leg -->
  <joint name="rf_side_swing" type="revolute">
    <origin xyz="0.100 -0.050 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="rf_side_link"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.785398" upper="1.570796" effort="2.4" velocity="10"/>
  </joint>
  <link name="rf_side_link">
    <inertial>
      <origin xyz="0 -0.022 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="1.6700e-05" ixy="0" ixz="0" iyy="1.6700e-05" iyz="0" izz="2.1300e-05"/>
    </inertial>
    <visual><origin xyz="0 -0.022 0" rpy="0 0 0"/><geometry><box size="0.04 0.044 0.03"/></geometry><material name="servo_black"/></visual>
  </link>
  <joint name="rf_hip" type="revolute">
    <origin xyz="0 -0.0439 0" rpy="0 0 0"/>
    <parent link="rf_side_link"/>
    <child link="rf_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.047198" upper="2.094395" effort="2.4" velocity="10"/>
  </joint>
  <link name="rf_thigh">
    <inertial>
      <origin xyz="0 0 -0.040" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.0440e-04" ixy="0" ixz="0" iyy="1.0440e-04" iyz="0" izz="7.2000e-06"/>
    </inertial>
    <visual><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.11"/></geometry><material name="link_orange"/></visual>
    <collision><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.11"/></geometry></collision>
  </link>
  <joint name="rf_knee" type="revolute">
    <origin xyz="0 0 -0.110" rpy="0 0 0"/>
    <parent link="rf_thigh"/>
    <child link="rf_shank"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.570796" upper="1.221730" effort="2.4" velocity="10"/>
  </joint>
  <link name="rf_shank">
    <inertial>
      <origin xyz="0 0 -0.055" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="3.0700e-05" ixy="0" ixz="0" iyy="3.0700e-05" iyz="0" izz="9.6000e-07"/>
    </inertial>
    <visual><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.008" length="0.11"/></geometry><material name="link_orange"/></visual>
    <collision><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.008" length="0.11"/></geometry></collision>
  </link>
  <joint name="rf_foot_fixed" type="fixed">
    <origin xyz="0 0 -0.110" rpy="0 0 0"/>
    <parent link="rf_shank"/>
    <child link="rf_foot"/>
  </joint>
  <link name="rf_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="5.7600e-07" ixy="0" ixz="0" iyy="5.7600e-07" iyz="0" izz="5.7600e-07"/>
    </inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.012"/></geometry><material name="foot_rubber"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.012"/></geometry></collision>
  </link>

  <!-- lh: hind left leg -->
  <joint name="lh_side_swing" type="revolute">
    <origin xyz="-0.100 0.050 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="lh_side_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.785398" upper="1.570796" effort="2.4" velocity="10"/>
  </joint>
  <link name="lh_side_link">
    <inertial>
      <origin xyz="0 0.022 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="1.6700e-05" ixy="0" ixz="0" iyy="1.6700e-05" iyz="0" izz="2.1300e-05"/>
    </inertial>
    <visual><origin xyz="0 0.022 0" rpy="0 0 0"/><geometry><box size="0.04 0.044 0.03"/></geometry><material name="servo_black"/></visual>
  </link>
  <joint name="lh_hip" type="revolute">
    <origin xyz="0 0.0439 0" rpy="0 0 0"/>
    <parent link="lh_side_link"/>
    <child link="lh_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.047198" upper="2.094395" effort="2.4" velocity="10"/>
  </joint>
  <link name="lh_thigh">
    <inertial>
      <origin xyz="0 0 -0.040" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.0440e-04" ixy="0" ixz="0" iyy="1.0440e-04" iyz="0" izz="7.2000e-06"/>
    </inertial>
    <visual><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.11"/></geometry><material name="link_orange"/></visual>
    <collision><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.11"/></geometry></collision>
  </link>
  <joint name="lh_knee" type="revolute">
    <origin xyz="0 0 -0.110" rpy="0 0 0"/>
    <parent link="lh_thigh"/>
    <child link="lh_shank"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.570796" upper="1.221730" effort="2.4" velocity="10"/>
  </joint>
  <link name="lh_shank">
    <inertial>
      <origin xyz="0 0 -0.055" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="3.0700e-05" ixy="0" ixz="0" iyy="3.0700e-05" iyz="0" izz="9.6000e-07"/>
    </inertial>
    <visual><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.008" length="0.11"/></geometry><material name="link_orange"/></visual>
    <collision><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.008" length="0.11"/></geometry></collision>
  </link>
  <joint name="lh_foot_fixed" type="fixed">
    <origin xyz="0 0 -0.110" rpy="0 0 0"/>
    <parent link="lh_shank"/>
    <child link="lh_foot"/>
  </joint>
  <link name="lh_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="5.7600e-07" ixy="0" ixz="0" iyy="5.7600e-07" iyz="0" izz="5.7600e-07"/>
    </inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.012"/></geometry><material name="foot_rubber"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.012"/></geometry></collision>
  </link>

  <!-- rh: hind right leg -->
  <joint name="rh_side_swing" type="revolute">
    <origin xyz="-0.100 -0.050 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="rh_side_link"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.785398" upper="1.570796" effort="2.4" velocity="10"/>
  </joint>
  <link name="rh_side_link">
    <inertial>
      <origin xyz="0 -0.022 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="1.6700e-05" ixy="0" ixz="0" iyy="1.6700e-05" iyz="0" izz="2.1300e-05"/>
    </inertial>
    <visual><origin xyz="0 -0.022 0" rpy="0 0 0"/><geometry><box size="0.04 0.044 0.03"/></geometry><material name="servo_black"/></visual>
  </link>
  <joint name="rh_hip" type="revolute">
    <origin xyz="0 -0.0439 0" rpy="0 0 0"/>
    <parent link="rh_side_link"/>
    <child link="rh_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.047198" upper="2.094395" effort="2.4" velocity="10"/>
  </joint>
  <link name="rh_thigh">
    <inertial>
      <origin xyz="0 0 -0.040" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.0440e-04" ixy="0" ixz="0" iyy="1.0440e-04" iyz="0" izz="7.2000e-06"/>
    </inertial>
    <visual><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.11"/></geometry><material name="link_orange"/></visual>
    <collision><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.11"/></geometry></collision>
  </link>
  <joint name="rh_knee" type="revolute">
    <origin xyz="0 0 -0.110" rpy="0 0 0"/>
    <parent link="rh_thigh"/>
    <child link="rh_shank"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.570796" upper="1.221730" effort="2.4" velocity="10"/>
  </joint>
  <link name="rh_shank">
    <inertial>
      <origin xyz="0 0 -0.055" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="3.0700e-05" ixy="0" ixz="0" iyy="3.0700e-05" iyz="0" izz="9.6000e-07"/>
    </inertial>
    <visual><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.008" length="0.11"/></geometry><material name="link_orange"/></visual>
    <collision><origin xyz="0 0 -0.055" rpy="0 0 0"/><geometry><cylinder radius="0.008" length="0.11"/></geometry></collision>
  </link>
  <joint name="rh_foot_fixed" type="fixed">
    <origin xyz="0 0 -0.110" rpy="0 0 0"/>
    <parent link="rh_shank"/>
    <child link="rh_foot"/>
  </joint>
  <link name="rh_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="5.7600e-07" ixy="0" ixz="0" iyy="5.7600e-07" iyz="0" izz="5.7600e-07"/>
    </inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.012"/></geometry><material name="foot_rubber"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.012"/></geometry></collision>
  </link>
</robot>
