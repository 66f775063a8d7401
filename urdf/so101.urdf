<?xml version="1.0"?>
<!--
  SO-101 arm (TheRobotStudio SO-ARM100 project, the LeRobot community's leader/follower arm):
  kinematics and inertial parameters only, no meshes.

  Source: TheRobotStudio/SO-ARM100, Simulation/SO101/so101_new_calib.urdf (generated with
  onshape-to-robot from the project's Onshape CAD; "new calibration": each joint's zero is the
  middle of its range), repository snapshot fda892cba81032c46c40976a48c9ceadbf40a9ca
  (2026-02-26). License: Apache License 2.0 (the repository's LICENSE). Copied from it: every
  <origin>, <axis>, <limit lower/upper>, <mass> and <inertia> below, and the link and joint
  names (LeRobot's joint names). Effort limits: 2.94 N m, the STS3215 servo's force range in
  the same project's MJCF model (Simulation/SO101/so101_new_calib.xml, class "sts3215"); the
  URDF's own effort="10" is a placeholder. The servo's reflected rotor inertia (armature
  0.028 kg m^2), damping (0.60 N m s/rad) and friction (0.052 N m) from that MJCF class are
  not URDF quantities: the so101 scenario sets them ([robot] armature, [plant] viscous and
  coulomb).

  Changes from the source, all of them: the <visual> and <collision> elements (STL meshes
  under assets/) and the <transmission> blocks are left out; the joints are listed root to
  tip (the source lists them tip to root); the massless gripper_frame_link (a tool frame 9.8
  cm out from the wrist roll axis) is kept as a frame without an <inertial>.

  The gripper is the sixth revolute joint (the moving jaw), so the tip of the longest chain,
  the default end effector, is moving_jaw_so101_v1_link (at the jaw's hinge).
-->
<robot name="so101">
  <link name="base_link">
    <inertial>
      <origin xyz="0.0137179 -5.19711e-05 0.0334843" rpy="0 0 0"/>
      <mass value="0.147"/>
      <inertia ixx="0.000114686" ixy="-4.59787e-07" ixz="4.97151e-06" iyy="0.000136117" iyz="9.75275e-08" izz="0.000130364"/>
    </inertial>
  </link>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="-0.0307604 -1.66727e-05 -0.0252713" rpy="0 0 0"/>
      <mass value="0.100006"/>
      <inertia ixx="8.3759e-05" ixy="7.55525e-08" ixz="-1.16342e-06" iyy="8.10403e-05" iyz="1.54663e-07" izz="2.39783e-05"/>
    </inertial>
  </link>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="-0.0898471 -0.00838224 0.0184089" rpy="0 0 0"/>
      <mass value="0.103"/>
      <inertia ixx="4.08002e-05" ixy="-1.97819e-05" ixz="-4.03016e-08" iyy="0.000147318" iyz="8.97326e-09" izz="0.000142487"/>
    </inertial>
  </link>
  <link name="lower_arm_link">
    <inertial>
      <origin xyz="-0.0980701 0.00324376 0.0182831" rpy="0 0 0"/>
      <mass value="0.104"/>
      <inertia ixx="2.87438e-05" ixy="7.41152e-06" ixz="1.26409e-06" iyy="0.000159844" iyz="-4.90188e-08" izz="0.00014529"/>
    </inertial>
  </link>
  <link name="wrist_link">
    <inertial>
      <origin xyz="-0.000103312 -0.0386143 0.0281156" rpy="0 0 0"/>
      <mass value="0.079"/>
      <inertia ixx="3.68263e-05" ixy="1.7893e-08" ixz="-5.28128e-08" iyy="2.5391e-05" iyz="3.6412e-06" izz="2.1e-05"/>
    </inertial>
  </link>
  <link name="gripper_link">
    <inertial>
      <origin xyz="0.000213627 0.000245138 -0.025187" rpy="0 0 0"/>
      <mass value="0.087"/>
      <inertia ixx="2.75087e-05" ixy="-3.35241e-07" ixz="-5.7352e-06" iyy="4.33657e-05" iyz="-5.17847e-08" izz="3.45059e-05"/>
    </inertial>
  </link>
  <link name="gripper_frame_link"/>
  <link name="moving_jaw_so101_v1_link">
    <inertial>
      <origin xyz="-0.00157495 -0.0300244 0.0192755" rpy="0 0 0"/>
      <mass value="0.012"/>
      <inertia ixx="6.61427e-06" ixy="-3.19807e-07" ixz="-5.90717e-09" iyy="1.89032e-06" iyz="-1.09945e-07" izz="5.28738e-06"/>
    </inertial>
  </link>

  <joint name="shoulder_pan" type="revolute">
    <origin xyz="0.0388353 -8.97657e-09 0.0624" rpy="3.14159 4.18253e-17 -3.14159"/>
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <axis xyz="0 0 1"/>
    <limit effort="2.94" velocity="10" lower="-1.91986" upper="1.91986"/>
  </joint>
  <joint name="shoulder_lift" type="revolute">
    <origin xyz="-0.0303992 -0.0182778 -0.0542" rpy="-1.5708 -1.5708 0"/>
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <axis xyz="0 0 1"/>
    <limit effort="2.94" velocity="10" lower="-1.74533" upper="1.74533"/>
  </joint>
  <!-- the source notes a 5-degree calibration offset applied to this joint's limits -->
  <joint name="elbow_flex" type="revolute">
    <origin xyz="-0.11257 -0.028 1.73763e-16" rpy="-3.63608e-16 8.74301e-16 1.5708"/>
    <parent link="upper_arm_link"/>
    <child link="lower_arm_link"/>
    <axis xyz="0 0 1"/>
    <limit effort="2.94" velocity="10" lower="-1.69" upper="1.69"/>
  </joint>
  <joint name="wrist_flex" type="revolute">
    <origin xyz="-0.1349 0.0052 3.62355e-17" rpy="4.02456e-15 8.67362e-16 -1.5708"/>
    <parent link="lower_arm_link"/>
    <child link="wrist_link"/>
    <axis xyz="0 0 1"/>
    <limit effort="2.94" velocity="10" lower="-1.65806" upper="1.65806"/>
  </joint>
  <joint name="wrist_roll" type="revolute">
    <origin xyz="5.55112e-17 -0.0611 0.0181" rpy="1.5708 0.0486795 3.14159"/>
    <parent link="wrist_link"/>
    <child link="gripper_link"/>
    <axis xyz="0 0 1"/>
    <limit effort="2.94" velocity="10" lower="-2.74385" upper="2.84121"/>
  </joint>
  <joint name="gripper_frame_joint" type="fixed">
    <origin xyz="-0.0079 -0.000218121 -0.0981274" rpy="0 3.14159 0"/>
    <parent link="gripper_link"/>
    <child link="gripper_frame_link"/>
  </joint>
  <joint name="gripper" type="revolute">
    <origin xyz="0.0202 0.0188 -0.0234" rpy="1.5708 -5.24284e-08 -1.41553e-15"/>
    <parent link="gripper_link"/>
    <child link="moving_jaw_so101_v1_link"/>
    <axis xyz="0 0 1"/>
    <limit effort="2.94" velocity="10" lower="-0.174533" upper="1.74533"/>
  </joint>
</robot>
