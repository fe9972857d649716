<?xml version="1.0"?>
<!--
  HIWIN RA610-1355, six-axis arm with a 10 kg payload, as simulated by ilccf.

  Kinematics: HIWIN's public ROS description of the RA610-1355 (metres, parent -> child origin
  offsets, identity rotations), as listed in SPEC.md section 1:
    joint_1 (0, 0, 0.191) z; joint_2 (0, 0.140, 0.255) x; joint_3 (0, 0, 0.642) x;
    joint_4 (0, 0.1495, 0.160) y; joint_5 (0, 0.4025, 0) x; joint_6 (0, 0.080, 0) y;
    flange (0, 0.016, 0) from link_6.
  The tool frame sits 0.036 m beyond the link_6 origin (0.020 m beyond the flange) and is rotated by
  -pi/2 about x so that its z-axis (the tool axis O) is the link_6 y-axis, the joint_6 axis.

  Inertial parameters: HIWIN publishes none. These are engineering estimates for an arm of this size
  (about 75 kg of moving mass, in line with the 10 kg payload class): each link is a uniform solid
  cylinder along the segment it spans, its centre of mass at the middle of that segment, its inertia
  about the centre of mass from the closed forms I_axis = m a^2 / 2, I_perp = m (3 a^2 + l^2) / 12.
    link_1 turret   30 kg, a 0.15 m, l 0.30 m, axis z
    link_2 upper arm 20 kg, a 0.08 m, l 0.642 m, axis z
    link_3 elbow    12 kg, a 0.08 m, l 0.25 m, axis y
    link_4 forearm   8 kg, a 0.06 m, l 0.4025 m, axis y
    link_5 wrist     3 kg, a 0.05 m, l 0.10 m, axis y
    link_6 flange    1 kg, a 0.04 m, l 0.032 m, axis y
  With computed torque the closed loop does not depend on these values when the nominal model is
  exact; they matter for the servo's sampled-data effects and for model uncertainty (SPEC section 5).
  Effort and velocity limits are estimates for a 10 kg-payload arm (HIWIN publishes none): the
  servo saturates its torque at the effort limit, and every run counts the samples beyond any limit.
-->
<robot name="ra610_1355">
  <link name="base_link"/>

  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.191" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8792" upper="2.8792" effort="2000" velocity="3.0"/>
  </joint>
  <link name="link_1">
    <inertial>
      <origin xyz="0 0.07 0.13" rpy="0 0 0"/>
      <mass value="30.0"/>
      <inertia ixx="0.39375" ixy="0" ixz="0" iyy="0.39375" iyz="0" izz="0.3375"/>
    </inertial>
  </link>

  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0.140 0.255" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.1812" upper="1.4832" effort="2000" velocity="3.0"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0 0 0.321" rpy="0 0 0"/>
      <mass value="20.0"/>
      <inertia ixx="0.71894" ixy="0" ixz="0" iyy="0.71894" iyz="0" izz="0.064"/>
    </inertial>
  </link>

  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 0.642" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.9597" upper="3.2282" effort="1000" velocity="3.0"/>
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="0 0.075 0.08" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="0.08170" ixy="0" ixz="0" iyy="0.0384" iyz="0" izz="0.08170"/>
    </inertial>
  </link>

  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0.1495 0.160" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.3155" upper="3.3155" effort="500" velocity="5.0"/>
  </joint>
  <link name="link_4">
    <inertial>
      <origin xyz="0 0.20125 0" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.11520" ixy="0" ixz="0" iyy="0.0144" iyz="0" izz="0.11520"/>
    </inertial>
  </link>

  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 0.4025 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.0067" upper="2.0067" effort="500" velocity="5.0"/>
  </joint>
  <link name="link_5">
    <inertial>
      <origin xyz="0 0.04 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.004375" ixy="0" ixz="0" iyy="0.00375" iyz="0" izz="0.004375"/>
    </inertial>
  </link>

  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 0.080 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1415" upper="3.1415" effort="200" velocity="8.0"/>
  </joint>
  <link name="link_6">
    <inertial>
      <origin xyz="0 0.008 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.000485" ixy="0" ixz="0" iyy="0.0008" iyz="0" izz="0.000485"/>
    </inertial>
  </link>

  <joint name="flange_joint" type="fixed">
    <parent link="link_6"/>
    <child link="flange"/>
    <origin xyz="0 0.016 0" rpy="0 0 0"/>
  </joint>
  <link name="flange"/>

  <joint name="tool_joint" type="fixed">
    <parent link="flange"/>
    <child link="tool"/>
    <origin xyz="0 0.020 0" rpy="-1.5707963267948966 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
