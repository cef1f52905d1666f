<?xml version="1.0"?>
<robot name="three_finger_hand">
  <link name="palm">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0"/><mass value="1"/><inertia ixx="0.000639583" ixy="0" ixz="0" iyy="0.000639583" iyz="0" izz="0.0010125"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><cylinder radius="0.045" length="0.04"/></geometry><material name="m_palm"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="0 0 0"/><geometry><cylinder radius="0.045" length="0.04"/></geometry></collision>
  </link>
  <joint name="spread_1" type="revolute">
    <parent link="palm"/><child link="base_1"/>
    <origin xyz="0.025 0.025 0.02" rpy="0 0 3.14159"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.5708" effort="2" velocity="2"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="base_1">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <joint name="prox_1" type="revolute">
    <parent link="base_1"/><child link="proximal_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="2.44" effort="1.89" velocity="2"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="proximal_1">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0.035"/><mass value="0.1"/><inertia ixx="4.29667e-05" ixy="0" ixz="0" iyy="4.48667e-05" iyz="0" izz="6.16667e-06"/></inertial>
    <visual><origin xyz="0 0 0.035"/><geometry><box size="0.022 0.016 0.07"/></geometry><material name="m_proximal_1"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="0 0 0.035"/><geometry><box size="0.022 0.016 0.07"/></geometry></collision>
  </link>
  <joint name="dist_1" type="revolute">
    <parent link="proximal_1"/><child link="distal_1"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.84" effort="0.945" velocity="2"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="distal_1">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0.028"/><mass value="0.06"/><inertia ixx="1.666e-05" ixy="0" ixz="0" iyy="1.768e-05" iyz="0" izz="2.98e-06"/></inertial>
    <visual><origin xyz="0 0 0.028"/><geometry><box size="0.02 0.014 0.056"/></geometry><material name="m_distal_1"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="0 0 0.028"/><geometry><box size="0.02 0.014 0.056"/></geometry></collision>
  </link>
  <joint name="pad_1_mount" type="fixed">
    <parent link="distal_1"/><child link="pad_1"/>
    <origin xyz="0 0.009 0.0408" rpy="0 0 1.5708"/>
  </joint>
  <link name="pad_1">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.001 0 0"/><mass value="0.002"/><inertia ixx="7.84683e-08" ixy="0" ixz="0" iyy="5.70933e-08" iyz="0" izz="2.27083e-08"/></inertial>
    <visual><origin xyz="-0.001 0 0"/><geometry><box size="0.002 0.0115 0.0184"/></geometry><material name="m_pad_1"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><origin xyz="-0.001 0 0"/><geometry><box size="0.002 0.0115 0.0184"/></geometry></collision>
  </link>
  <joint name="spread_2" type="revolute">
    <parent link="palm"/><child link="base_2"/>
    <origin xyz="-0.025 0.025 0.02" rpy="0 0 3.14159"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.5708" effort="2" velocity="2"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="base_2">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <joint name="prox_2" type="revolute">
    <parent link="base_2"/><child link="proximal_2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="2.44" effort="1.89" velocity="2"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="proximal_2">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0.035"/><mass value="0.1"/><inertia ixx="4.29667e-05" ixy="0" ixz="0" iyy="4.48667e-05" iyz="0" izz="6.16667e-06"/></inertial>
    <visual><origin xyz="0 0 0.035"/><geometry><box size="0.022 0.016 0.07"/></geometry><material name="m_proximal_2"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="0 0 0.035"/><geometry><box size="0.022 0.016 0.07"/></geometry></collision>
  </link>
  <joint name="dist_2" type="revolute">
    <parent link="proximal_2"/><child link="distal_2"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.84" effort="0.945" velocity="2"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="distal_2">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0.028"/><mass value="0.06"/><inertia ixx="1.666e-05" ixy="0" ixz="0" iyy="1.768e-05" iyz="0" izz="2.98e-06"/></inertial>
    <visual><origin xyz="0 0 0.028"/><geometry><box size="0.02 0.014 0.056"/></geometry><material name="m_distal_2"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="0 0 0.028"/><geometry><box size="0.02 0.014 0.056"/></geometry></collision>
  </link>
  <joint name="pad_2_mount" type="fixed">
    <parent link="distal_2"/><child link="pad_2"/>
    <origin xyz="0 0.009 0.0408" rpy="0 0 1.5708"/>
  </joint>
  <link name="pad_2">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.001 0 0"/><mass value="0.002"/><inertia ixx="7.84683e-08" ixy="0" ixz="0" iyy="5.70933e-08" iyz="0" izz="2.27083e-08"/></inertial>
    <visual><origin xyz="-0.001 0 0"/><geometry><box size="0.002 0.0115 0.0184"/></geometry><material name="m_pad_2"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><origin xyz="-0.001 0 0"/><geometry><box size="0.002 0.0115 0.0184"/></geometry></collision>
  </link>
  <joint name="spread_3" type="fixed">
    <parent link="palm"/><child link="base_3"/>
    <origin xyz="0 -0.025 0.02" rpy="0 0 0"/>
  </joint>
  <link name="base_3">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <joint name="prox_3" type="revolute">
    <parent link="base_3"/><child link="proximal_3"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="2.44" effort="1.89" velocity="2"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="proximal_3">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0.035"/><mass value="0.1"/><inertia ixx="4.29667e-05" ixy="0" ixz="0" iyy="4.48667e-05" iyz="0" izz="6.16667e-06"/></inertial>
    <visual><origin xyz="0 0 0.035"/><geometry><box size="0.022 0.016 0.07"/></geometry><material name="m_proximal_3"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="0 0 0.035"/><geometry><box size="0.022 0.016 0.07"/></geometry></collision>
  </link>
  <joint name="dist_3" type="revolute">
    <parent link="proximal_3"/><child link="distal_3"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.84" effort="0.945" velocity="2"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="distal_3">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0.028"/><mass value="0.06"/><inertia ixx="1.666e-05" ixy="0" ixz="0" iyy="1.768e-05" iyz="0" izz="2.98e-06"/></inertial>
    <visual><origin xyz="0 0 0.028"/><geometry><box size="0.02 0.014 0.056"/></geometry><material name="m_distal_3"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="0 0 0.028"/><geometry><box size="0.02 0.014 0.056"/></geometry></collision>
  </link>
  <joint name="pad_3_mount" type="fixed">
    <parent link="distal_3"/><child link="pad_3"/>
    <origin xyz="0 0.009 0.0408" rpy="0 0 1.5708"/>
  </joint>
  <link name="pad_3">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.001 0 0"/><mass value="0.002"/><inertia ixx="7.84683e-08" ixy="0" ixz="0" iyy="5.70933e-08" iyz="0" izz="2.27083e-08"/></inertial>
    <visual><origin xyz="-0.001 0 0"/><geometry><box size="0.002 0.0115 0.0184"/></geometry><material name="m_pad_3"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><origin xyz="-0.001 0 0"/><geometry><box size="0.002 0.0115 0.0184"/></geometry></collision>
  </link>
</robot>
