<?xml version="1.0"?>
<!--
  A test arm written for tests/test_robot.py, shaped like descriptions as ROS packages ship
  them. It holds every construct the loader must read (teleop_live/urdf_tree.py):
  - joints listed out of kinematic order, and <joint name=.../> references inside
    <transmission>, <gazebo> and <ros2_control> blocks (not kinematic joints);
  - mesh visuals under package://, a relative path and file://, none of which exist;
  - principal, negative principal and non-principal (unit and non-unit) axes;
  - a continuous joint, joint limits with effort limits, an effort of 0 (no effort limit);
  - a mimic joint on a branch (the right finger follows the left one);
  - fixed branches (a camera frame) and a fixed tool frame.
  Independent joints, root to tip: shoulder_pan, shoulder_lift, elbow, wrist_roll,
  finger_left; the tip of the longest chain is finger_left_tip.
-->
<robot name="real_arm">
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>

  <!-- joints first, in reverse order, as some generators write them -->
  <joint name="finger_right_joint" type="revolute">
    <parent link="wrist_link"/>
    <child link="finger_right"/>
    <origin xyz="0.05 -0.02 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.8" upper="0.1" effort="2" velocity="1"/>
    <mimic joint="finger_left_joint" multiplier="-1.0" offset="0.05"/>
  </joint>
  <joint name="finger_left_joint" type="revolute">
    <parent link="wrist_link"/>
    <child link="finger_left"/>
    <origin xyz="0.05 0.02 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.1" upper="0.8" effort="2" velocity="1"/>
  </joint>
  <joint name="finger_left_tip_joint" type="fixed">
    <parent link="finger_left"/>
    <child link="finger_left_tip"/>
    <origin xyz="0.04 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="camera_joint" type="fixed">
    <parent link="wrist_link"/>
    <child link="camera_link"/>
    <origin xyz="0.02 0 0.04" rpy="0 -0.3 0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="wrist_link"/>
    <child link="tool0"/>
    <origin xyz="0.06 0 0" rpy="0 1.5707963 0"/>
  </joint>
  <joint name="wrist_roll" type="continuous">
    <parent link="forearm"/>
    <child link="wrist_link"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="8" velocity="3"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.30 0 0.02" rpy="0.1 0 0"/>
    <axis xyz="0 1 1"/>
    <limit lower="-2.5" upper="2.5" effort="20" velocity="3"/>
  </joint>
  <joint name="shoulder_lift" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm"/>
    <origin xyz="0 0.05 0.10" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.8" upper="1.8" effort="0" velocity="3"/>
  </joint>
  <joint name="shoulder_pan" type="revolute">
    <parent link="base_link_inertia"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.12" rpy="0 0 0.2"/>
    <axis xyz="0.1 0 0.995"/>
    <limit lower="-3.0" upper="3.0" effort="40" velocity="3"/>
  </joint>
  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/>
    <child link="base_link_inertia"/>
    <origin xyz="0 0 0" rpy="0 0 3.14159265"/>
  </joint>

  <link name="base_link"/>
  <link name="base_link_inertia">
    <visual>
      <geometry><mesh filename="package://fake_description/meshes/base.dae"/></geometry>
    </visual>
    <inertial>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="shoulder_link">
    <visual>
      <geometry><mesh filename="package://fake_description/meshes/shoulder.stl"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <geometry><mesh filename="package://fake_description/meshes/collision/shoulder.stl"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0.01 0.03" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.004" ixy="0.0001" ixz="0" iyy="0.005" iyz="0.0002" izz="0.003"/>
    </inertial>
  </link>
  <link name="upper_arm">
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963 0"/>
      <geometry><mesh filename="meshes/upper_arm.dae" scale="0.001 0.001 0.001"/></geometry>
    </visual>
    <inertial>
      <origin xyz="0.15 0 0.01" rpy="0 0.2 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.002" ixy="0" ixz="0.0003" iyy="0.016" iyz="0" izz="0.016"/>
    </inertial>
  </link>
  <link name="forearm">
    <visual>
      <geometry><mesh filename="file:///nonexistent/forearm.stl"/></geometry>
    </visual>
    <inertial>
      <origin xyz="0.12 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.006"/>
    </inertial>
  </link>
  <link name="wrist_link">
    <inertial>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0004"/>
    </inertial>
  </link>
  <link name="finger_left">
    <inertial>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.00002" iyz="0" izz="0.00002"/>
    </inertial>
  </link>
  <link name="finger_left_tip"/>
  <link name="finger_right">
    <inertial>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.00002" iyz="0" izz="0.00002"/>
    </inertial>
  </link>
  <link name="camera_link"/>
  <link name="tool0"/>

  <transmission name="shoulder_pan_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder_pan">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="shoulder_pan_motor">
      <mechanicalReduction>100</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="elbow_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="elbow"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="elbow_motor"><mechanicalReduction>100</mechanicalReduction></actuator>
  </transmission>
  <gazebo reference="upper_arm">
    <material>Gazebo/Orange</material>
  </gazebo>
  <gazebo>
    <plugin name="gazebo_ros2_control" filename="libgazebo_ros2_control.so">
      <parameters>controllers.yaml</parameters>
    </plugin>
    <joint name="gazebo_only_joint" type="prismatic"/>
  </gazebo>
  <ros2_control name="real_arm_system" type="system">
    <hardware><plugin>mock_components/GenericSystem</plugin></hardware>
    <joint name="shoulder_pan">
      <command_interface name="effort"/>
      <state_interface name="position"/>
    </joint>
    <joint name="wrist_roll">
      <command_interface name="effort"/>
    </joint>
  </ros2_control>
</robot>
