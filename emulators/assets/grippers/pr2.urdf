<?xml version="1.0"?>
<robot name="pr2">
  <link name="palm">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0"/><mass value="0.8"/><inertia ixx="0.000226667" ixy="0" ixz="0" iyy="0.00198667" iyz="0" izz="0.00209333"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.17 0.05 0.03"/></geometry><material name="m_palm"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.17 0.05 0.03"/></geometry></collision>
  </link>
  <joint name="jaw_l" type="prismatic">
    <parent link="palm"/><child link="finger_l"/>
    <origin xyz="-0.048 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.045" effort="200" velocity="0.5"/>
    <dynamics damping="2" friction="0"/>
  </joint>
  <link name="finger_l">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.006 0 0.0475"/><mass value="0.1"/><inertia ixx="3.92417e-05" ixy="0" ixz="0" iyy="3.64083e-05" iyz="0" izz="5.23333e-06"/></inertial>
    <visual><origin xyz="-0.006 0 0.0475"/><geometry><box size="0.012 0.022 0.065"/></geometry><material name="m_finger_l"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="-0.006 0 0.0475"/><geometry><box size="0.012 0.022 0.065"/></geometry></collision>
  </link>
  <joint name="pad_l_mount" type="fixed">
    <parent link="finger_l"/><child link="pad_l"/>
    <origin xyz="0.003 0 0.061" rpy="0 0 0"/>
  </joint>
  <link name="pad_l">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.0015 0 0"/><mass value="0.005"/><inertia ixx="5.1e-07" ixy="0" ixz="0" iyy="3.7875e-07" iyz="0" izz="1.3875e-07"/></inertial>
    <visual><origin xyz="-0.0015 0 0"/><geometry><box size="0.003 0.018 0.03"/></geometry><material name="m_pad_l"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><origin xyz="-0.0015 0 0"/><geometry><box size="0.003 0.018 0.03"/></geometry></collision>
  </link>
  <joint name="jaw_r" type="prismatic">
    <parent link="palm"/><child link="finger_r"/>
    <origin xyz="0.048 0 0" rpy="0 0 3.14159"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.045" effort="200" velocity="0.5"/>
    <dynamics damping="2" friction="0"/>
  </joint>
  <link name="finger_r">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.006 0 0.0475"/><mass value="0.1"/><inertia ixx="3.92417e-05" ixy="0" ixz="0" iyy="3.64083e-05" iyz="0" izz="5.23333e-06"/></inertial>
    <visual><origin xyz="-0.006 0 0.0475"/><geometry><box size="0.012 0.022 0.065"/></geometry><material name="m_finger_r"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="-0.006 0 0.0475"/><geometry><box size="0.012 0.022 0.065"/></geometry></collision>
  </link>
  <joint name="pad_r_mount" type="fixed">
    <parent link="finger_r"/><child link="pad_r"/>
    <origin xyz="0.003 0 0.061" rpy="0 0 0"/>
  </joint>
  <link name="pad_r">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.0015 0 0"/><mass value="0.005"/><inertia ixx="5.1e-07" ixy="0" ixz="0" iyy="3.7875e-07" iyz="0" izz="1.3875e-07"/></inertial>
    <visual><origin xyz="-0.0015 0 0"/><geometry><box size="0.003 0.018 0.03"/></geometry><material name="m_pad_r"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><origin xyz="-0.0015 0 0"/><geometry><box size="0.003 0.018 0.03"/></geometry></collision>
  </link>
</robot>
