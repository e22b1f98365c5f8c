<?xml version="1.0"?>
<!-- Staeubli RX90, generated from the data in issue 2: shoulder 0.420 m above the base plate,
     upper arm 0.450 m, forearm 0.450 m, no offsets, spherical wrist, flange 0.085 m past the
     wrist centre. Primitive geometry only. Frame link6 is the flange frame F. -->
<robot name="rx90" xmlns:drake="http://drake.mit.edu">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.1"/><mass value="40.0"/><inertia ixx="0.35" iyy="0.35" izz="0.3" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.02" rpy="0 0 0"/><geometry><cylinder radius="0.16" length="0.04"/></geometry><material><color rgba="0.85 0.85 0.82 1"/></material></visual>
    <visual><origin xyz="0 0 0.17" rpy="0 0 0"/><geometry><cylinder radius="0.11" length="0.26"/></geometry><material><color rgba="0.85 0.85 0.82 1"/></material></visual>
    <collision><origin xyz="0 0 0.02" rpy="0 0 0"/><geometry><cylinder radius="0.16" length="0.04"/></geometry></collision>
    <collision><origin xyz="0 0 0.17" rpy="0 0 0"/><geometry><cylinder radius="0.11" length="0.26"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial><origin xyz="0 0 0.33"/><mass value="25.0"/><inertia ixx="0.4" iyy="0.4" izz="0.2" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.36" rpy="0 0 0"/><geometry><cylinder radius="0.1" length="0.12"/></geometry><material><color rgba="0.95 0.55 0.15 1"/></material></visual>
    <visual><origin xyz="0 0 0.42" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.11" length="0.24"/></geometry><material><color rgba="0.95 0.55 0.15 1"/></material></visual>
    <collision><origin xyz="0 0 0.42" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.11" length="0.24"/></geometry></collision>
  </link>
  <link name="link2">
    <inertial><origin xyz="0 0 0.225"/><mass value="20.0"/><inertia ixx="0.42" iyy="0.42" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0.0 0.225" rpy="0 0 0"/><geometry><box size="0.09 0.14 0.45"/></geometry><material><color rgba="0.85 0.85 0.82 1"/></material></visual>
    <visual><origin xyz="0 0 0.45" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.09" length="0.16"/></geometry><material><color rgba="0.85 0.85 0.82 1"/></material></visual>
    <collision><origin xyz="0 0.0 0.225" rpy="0 0 0"/><geometry><box size="0.09 0.14 0.3"/></geometry></collision>
  </link>
  <link name="link3">
    <inertial><origin xyz="0 0 0.1"/><mass value="12.0"/><inertia ixx="0.08" iyy="0.08" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.2"/></geometry><material><color rgba="0.95 0.55 0.15 1"/></material></visual>
    <collision><origin xyz="0 0 0.12" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.14"/></geometry></collision>
  </link>
  <link name="link4">
    <inertial><origin xyz="0 0 0.12"/><mass value="8.0"/><inertia ixx="0.05" iyy="0.05" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.11" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.22"/></geometry><material><color rgba="0.85 0.85 0.82 1"/></material></visual>
    <visual><origin xyz="0 0 0.25" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.03" length="0.06"/></geometry><material><color rgba="0.85 0.85 0.82 1"/></material></visual>
    <collision><origin xyz="0 0 0.08" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.14"/></geometry></collision>
  </link>
  <link name="link5">
    <inertial><origin xyz="0 0 0.04"/><mass value="3.0"/><inertia ixx="0.005" iyy="0.005" izz="0.003" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.045" rpy="0 0 0"/><geometry><cylinder radius="0.028" length="0.06"/></geometry><material><color rgba="0.95 0.55 0.15 1"/></material></visual>
  </link>
  <link name="link6">
    <inertial><origin xyz="0 0 -0.005"/><mass value="0.5"/><inertia ixx="0.0005" iyy="0.0005" izz="0.0008" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 -0.005" rpy="0 0 0"/><geometry><cylinder radius="0.028" length="0.01"/></geometry><material><color rgba="0.3 0.3 0.3 1"/></material></visual>
  </link>
  <joint name="joint1" type="revolute"><parent link="base_link"/><child link="link1"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.7925268032" upper="2.7925268032" velocity="6.2133721371" effort="2500"/><dynamics damping="1.0"/></joint>
  <transmission type="SimpleTransmission" name="joint1_tr"><actuator name="joint1_motor"/><joint name="joint1"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0 0 0.42"/><axis xyz="0 1 0"/><limit lower="-2.3998277215" upper="2.3998277215" velocity="6.2133721371" effort="2500"/><dynamics damping="1.0"/></joint>
  <transmission type="SimpleTransmission" name="joint2_tr"><actuator name="joint2_motor"/><joint name="joint2"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="joint3" type="revolute"><parent link="link2"/><child link="link3"/><origin xyz="0 0 0.45"/><axis xyz="0 1 0"/><limit lower="-2.4870941841" upper="2.4870941841" velocity="5.1661745859" effort="1200"/><dynamics damping="1.0"/></joint>
  <transmission type="SimpleTransmission" name="joint3_tr"><actuator name="joint3_motor"/><joint name="joint3"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="joint4" type="revolute"><parent link="link3"/><child link="link4"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/><limit lower="-4.7123889804" upper="4.7123889804" velocity="7.1383966407" effort="300"/><dynamics damping="1.0"/></joint>
  <transmission type="SimpleTransmission" name="joint4_tr"><actuator name="joint4_motor"/><joint name="joint4"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="joint5" type="revolute"><parent link="link4"/><child link="link5"/><origin xyz="0 0 0.25"/><axis xyz="0 1 0"/><limit lower="-1.8325957146" upper="2.0943951024" velocity="8.3775804096" effort="300"/><dynamics damping="1.0"/></joint>
  <transmission type="SimpleTransmission" name="joint5_tr"><actuator name="joint5_motor"/><joint name="joint5"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="joint6" type="revolute"><parent link="link5"/><child link="link6"/><origin xyz="0 0 0.085"/><axis xyz="0 0 1"/><limit lower="-4.7123889804" upper="4.7123889804" velocity="19.6349540849" effort="150"/><dynamics damping="1.0"/></joint>
  <transmission type="SimpleTransmission" name="joint6_tr"><actuator name="joint6_motor"/><joint name="joint6"/><mechanicalReduction>1</mechanicalReduction></transmission>
</robot>
