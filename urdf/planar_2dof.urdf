<?xml version="1.0"?>
<!--
  The 2-DOF planar arm of Yang, Hua and Guan's simulation (Section IV-A): two links moving in
  the vertical x-z plane, gravity (-z) in that plane. Both joints turn about -y, so q = 0 is
  horizontal and a positive angle lifts the link.
  Table I of the paper is lost: every number here is CHOSEN (nominal model).
    link 1: m1 = 1.0 kg, l1 = 0.40 m, uniform rod (CoM at l1/2, I = m l^2 / 12)
    link 2: m2 = 0.8 kg, l2 = 0.35 m, uniform rod
-->
<robot name="planar_2dof">
  <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="link_blue"><color rgba="0.20 0.45 0.85 1"/></material>
  <material name="link_orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="joint_dark"><color rgba="0.15 0.15 0.15 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.30"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="60" velocity="10"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.20 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.013333" iyz="0" izz="0.013333"/>
    </inertial>
    <visual>
      <origin xyz="0.20 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.022" length="0.40"/></geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.035" length="0.06"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.40 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="40" velocity="10"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.175 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.00016" ixy="0" ixz="0" iyy="0.0081667" iyz="0" izz="0.0081667"/>
    </inertial>
    <visual>
      <origin xyz="0.175 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.018" length="0.35"/></geometry>
      <material name="link_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.03" length="0.055"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>

  <joint name="ee_joint" type="fixed">
    <parent link="link2"/>
    <child link="ee"/>
    <origin xyz="0.35 0 0" rpy="0 0 0"/>
  </joint>

  <link name="ee">
    <visual>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
</robot>
