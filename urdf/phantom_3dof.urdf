<?xml version="1.0"?>
<!--
  A serial approximation of the SensAble PHANToM Premium 1.5 used in the paper's experiment
  (Section IV-B): base yaw (q1, about z), shoulder (q2, about -y) and elbow (q3, about -y).
  Link lengths l1 = l2 = 0.215 m are the published Premium 1.5 values (Cavusoglu, Feygin and
  Tendick, "A critical study of the mechanical and electrical properties of the PHANToM haptic
  interface and improvements for high-performance control", Presence 11(6), 2002).
  APPROXIMATION: the device drives its elbow through a parallelogram (q3 measured from the
  horizontal); here the elbow is a serial joint (q3 relative to link 1), and the counterweights
  are omitted. Masses and inertias are CHOSEN (the paper's Table I is lost):
    turret 0.30 kg, upper arm 0.12 kg, forearm 0.10 kg, uniform rods.
-->
<robot name="phantom_3dof">
  <material name="base_grey"><color rgba="0.30 0.30 0.33 1"/></material>
  <material name="turret"><color rgba="0.55 0.55 0.60 1"/></material>
  <material name="arm_blue"><color rgba="0.25 0.50 0.90 1"/></material>
  <material name="arm_orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="dark"><color rgba="0.12 0.12 0.12 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <geometry><box size="0.20 0.20 0.04"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <joint name="yaw" type="revolute">
    <parent link="base_link"/>
    <child link="turret"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7" upper="1.7" effort="5" velocity="10"/>
  </joint>

  <link name="turret">
    <inertial>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <mass value="0.30"/>
      <inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.0008" iyz="0" izz="0.0010"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.09"/></geometry>
      <material name="turret"/>
    </visual>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="turret"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.0" upper="1.9" effort="5" velocity="10"/>
  </joint>

  <link name="upper_arm">
    <inertial>
      <origin xyz="0.1075 0 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.00046225" iyz="0" izz="0.00046225"/>
    </inertial>
    <visual>
      <origin xyz="0.1075 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.011" length="0.215"/></geometry>
      <material name="arm_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.022" length="0.05"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.215 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.6" upper="0.6" effort="5" velocity="10"/>
  </joint>

  <link name="forearm">
    <inertial>
      <origin xyz="0.1075 0 0" rpy="0 0 0"/>
      <mass value="0.10"/>
      <inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.00038521" iyz="0" izz="0.00038521"/>
    </inertial>
    <visual>
      <origin xyz="0.1075 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.009" length="0.215"/></geometry>
      <material name="arm_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.018" length="0.045"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="stylus_joint" type="fixed">
    <parent link="forearm"/>
    <child link="ee"/>
    <origin xyz="0.215 0 0" rpy="0 0 0"/>
  </joint>

  <link name="ee">
    <visual>
      <geometry><sphere radius="0.015"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
</robot>
