<?xml version="1.0"?>
<!-- Parallel-jaw gripper for the RX90 flange: two prismatic fingers, opening 0-80 mm
     (each finger joint is the distance of its inner face from the centre plane, 0-40 mm;
     the right finger mimics the left, as a real parallel-jaw gripper's linkage does).
     The fingers are 100 mm wide bright plates: their top faces stick out beside the wrist, so
     the overhead camera sees them move (report Fig. 3) and the stereo tracker of chapter 3
     finds them. Frame gripper_body
     coincides with the flange frame F; the tool centre point "tcp" lies 0.09 m along F z. -->
<robot name="gripper" xmlns:drake="http://drake.mit.edu">
  <link name="gripper_body">
    <inertial><origin xyz="0 0 0.025"/><mass value="1.0"/><inertia ixx="0.0008" iyy="0.0008" izz="0.0008" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.02"/><geometry><box size="0.04 0.03 0.04"/></geometry><material><color rgba="0.25 0.25 0.28 1"/></material></visual>
    <visual><origin xyz="0 0 0.045"/><geometry><box size="0.02 0.11 0.01"/></geometry><material><color rgba="0.2 0.2 0.22 1"/></material></visual>
    <collision><origin xyz="0 0 0.02"/><geometry><box size="0.04 0.03 0.04"/></geometry></collision>
    <collision><origin xyz="0 0 0.045"/><geometry><box size="0.02 0.11 0.01"/></geometry></collision>
  </link>
  <link name="tcp"/>
  <joint name="tcp_weld" type="fixed"><parent link="gripper_body"/><child link="tcp"/><origin xyz="0 0 0.09"/></joint>
  <link name="left_finger">
    <inertial><origin xyz="0 0 0.025"/><mass value="0.12"/><inertia ixx="2.5e-5" iyy="1.25e-4" izz="1.0e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0.005 0.025"/><geometry><box size="0.10 0.01 0.05"/></geometry><material><color rgba="0.97 0.97 0.97 1"/></material></visual>
    <collision><origin xyz="0 0.005 0.025"/><geometry><box size="0.10 0.01 0.05"/></geometry><drake:proximity_properties><drake:compliant_hydroelastic/><drake:hydroelastic_modulus value="1.0e7"/><drake:mu_dynamic value="1.0"/><drake:mu_static value="1.0"/><drake:hunt_crossley_dissipation value="3.0"/></drake:proximity_properties></collision>
  </link>
  <joint name="left_finger_joint" type="prismatic"><parent link="gripper_body"/><child link="left_finger"/><origin xyz="0 0 0.05"/><axis xyz="0 1 0"/><limit lower="0" upper="0.04" velocity="0.2" effort="60"/><dynamics damping="2.0"/></joint>
  <transmission type="SimpleTransmission" name="left_tr"><actuator name="left_finger_motor"/><joint name="left_finger_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <link name="right_finger">
    <inertial><origin xyz="0 0 0.025"/><mass value="0.12"/><inertia ixx="2.5e-5" iyy="1.25e-4" izz="1.0e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 -0.005 0.025"/><geometry><box size="0.10 0.01 0.05"/></geometry><material><color rgba="0.97 0.97 0.97 1"/></material></visual>
    <collision><origin xyz="0 -0.005 0.025"/><geometry><box size="0.10 0.01 0.05"/></geometry><drake:proximity_properties><drake:compliant_hydroelastic/><drake:hydroelastic_modulus value="1.0e7"/><drake:mu_dynamic value="1.0"/><drake:mu_static value="1.0"/><drake:hunt_crossley_dissipation value="3.0"/></drake:proximity_properties></collision>
  </link>
  <joint name="right_finger_joint" type="prismatic"><parent link="gripper_body"/><child link="right_finger"/><origin xyz="0 0 0.05"/><axis xyz="0 -1 0"/><limit lower="0" upper="0.04" velocity="0.2" effort="60"/><mimic joint="left_finger_joint" multiplier="1" offset="0"/><dynamics damping="2.0"/></joint>
</robot>
