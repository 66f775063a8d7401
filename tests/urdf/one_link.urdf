<?xml version="1.0"?>
<!--
  One rigid link on one revolute joint about z (a horizontal plane: gravity along -z exerts no
  torque about the axis), for tests/test_transparency.py's closed forms.
    link: m = 1.0 kg, centre of mass 0.2 m from the joint, I_com,zz = 0.01 kg m^2, so
          I = I_com,zz + m d^2 = 0.05 kg m^2 about the joint
    tip:  a massless frame 0.5 m from the joint (the end effector), fixed to the link
  The limits are wide (+-100 rad): the joint stops never act in a test's run.
-->
<robot name="one_link">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-100" upper="100" effort="1000" velocity="100"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link1"/>
    <child link="tip"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
