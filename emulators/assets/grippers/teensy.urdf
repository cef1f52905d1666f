<?xml version="1.0"?>
<robot name="teensy">
  <link name="palm">
    <contact><lateral_friction value="0.9"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0"/><mass value="0.5"/><inertia ixx="0.000141667" ixy="0" ixz="0" iyy="0.00154167" iyz="0" izz="0.00160833"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.19 0.05 0.03"/></geometry><material name="m_palm"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.19 0.05 0.03"/></geometry></collision>
  </link>
  <joint name="jaw_l" type="prismatic">
    <parent link="palm"/><child link="finger_l"/>
    <origin xyz="-0.058 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.055" effort="80" velocity="0.5"/>
    <dynamics damping="1" friction="0"/>
  </joint>
  <link name="finger_l">
    <contact><lateral_friction value="0.9"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.005 0 0.055"/><mass value="0.06"/><inertia ixx="3.4e-05" ixy="0" ixz="0" iyy="3.25e-05" iyz="0" izz="2.5e-06"/></inertial>
    <visual><origin xyz="-0.005 0 0.055"/><geometry><box size="0.01 0.02 0.08"/></geometry><material name="m_finger_l"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="-0.005 0 0.055"/><geometry><box size="0.01 0.02 0.08"/></geometry></collision>
  </link>
  <joint name="pad_l_mount" type="fixed">
    <parent link="finger_l"/><child link="pad_l"/>
    <origin xyz="0.003 0 0.061" rpy="0 0 0"/>
  </joint>
  <link name="pad_l">
    <contact><lateral_friction value="0.9"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.0015 0 0"/><mass value="0.004"/><inertia ixx="1.26533e-06" ixy="0" ixz="0" iyy="1.203e-06" iyz="0" izz="6.83333e-08"/></inertial>
    <visual><origin xyz="-0.0015 0 0"/><geometry><box size="0.003 0.014 0.06"/></geometry><material name="m_pad_l"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><origin xyz="-0.0015 0 0"/><geometry><box size="0.003 0.014 0.06"/></geometry></collision>
  </link>
  <joint name="jaw_r" type="prismatic">
    <parent link="palm"/><child link="finger_r"/>
    <origin xyz="0.058 0 0" rpy="0 0 3.14159"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.055" effort="80" velocity="0.5"/>
    <dynamics damping="1" friction="0"/>
  </joint>
  <link name="finger_r">
    <contact><lateral_friction value="0.9"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.005 0 0.055"/><mass value="0.06"/><inertia ixx="3.4e-05" ixy="0" ixz="0" iyy="3.25e-05" iyz="0" izz="2.5e-06"/></inertial>
    <visual><origin xyz="-0.005 0 0.055"/><geometry><box size="0.01 0.02 0.08"/></geometry><material name="m_finger_r"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="-0.005 0 0.055"/><geometry><box size="0.01 0.02 0.08"/></geometry></collision>
  </link>
  <joint name="pad_r_mount" type="fixed">
    <parent link="finger_r"/><child link="pad_r"/>
    <origin xyz="0.003 0 0.061" rpy="0 0 0"/>
  </joint>
  <link name="pad_r">
    <contact><lateral_friction value="0.9"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.0015 0 0"/><mass value="0.004"/><inertia ixx="1.26533e-06" ixy="0" ixz="0" iyy="1.203e-06" iyz="0" izz="6.83333e-08"/></inertial>
    <visual><origin xyz="-0.0015 0 0"/><geometry><box size="0.003 0.014 0.06"/></geometry><material name="m_pad_r"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><origin xyz="-0.0015 0 0"/><geometry><box size="0.003 0.014 0.06"/></geometry></collision>
  </link>
</robot>
