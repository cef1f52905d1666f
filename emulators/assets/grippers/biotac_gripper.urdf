<?xml version="1.0"?>
<robot name="biotac_gripper">
  <link name="palm">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0"/><mass value="0.6"/><inertia ixx="0.00017" ixy="0" ixz="0" iyy="0.001665" iyz="0" izz="0.001745"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.18 0.05 0.03"/></geometry><material name="m_palm"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.18 0.05 0.03"/></geometry></collision>
  </link>
  <joint name="jaw_l" type="prismatic">
    <parent link="palm"/><child link="finger_l"/>
    <origin xyz="-0.054 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.05" effort="60" velocity="0.5"/>
    <dynamics damping="1" friction="0"/>
  </joint>
  <link name="finger_l">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.007 0 0.05"/><mass value="0.08"/><inertia ixx="3.43733e-05" ixy="0" ixz="0" iyy="3.39733e-05" iyz="0" izz="3.01333e-06"/></inertial>
    <visual><origin xyz="-0.007 0 0.05"/><geometry><box size="0.014 0.016 0.07"/></geometry><material name="m_finger_l"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="-0.007 0 0.05"/><geometry><box size="0.014 0.016 0.07"/></geometry></collision>
  </link>
  <joint name="pad_l_mount" type="fixed">
    <parent link="finger_l"/><child link="pad_l"/>
    <origin xyz="0.004 0 0.071" rpy="0 0 0"/>
  </joint>
  <link name="pad_l">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.002 0 0"/><mass value="0.01"/><inertia ixx="6.43333e-07" ixy="0" ixz="0" iyy="4.93333e-07" iyz="0" izz="1.76667e-07"/></inertial>
    <visual><origin xyz="-0.002 0 0"/><geometry><box size="0.004 0.014 0.024"/></geometry><material name="m_pad_l"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><origin xyz="-0.002 0 0"/><geometry><box size="0.004 0.014 0.024"/></geometry></collision>
  </link>
  <joint name="jaw_r" type="prismatic">
    <parent link="palm"/><child link="finger_r"/>
    <origin xyz="0.054 0 0" rpy="0 0 3.14159"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.05" effort="60" velocity="0.5"/>
    <dynamics damping="1" friction="0"/>
  </joint>
  <link name="finger_r">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.007 0 0.05"/><mass value="0.08"/><inertia ixx="3.43733e-05" ixy="0" ixz="0" iyy="3.39733e-05" iyz="0" izz="3.01333e-06"/></inertial>
    <visual><origin xyz="-0.007 0 0.05"/><geometry><box size="0.014 0.016 0.07"/></geometry><material name="m_finger_r"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="-0.007 0 0.05"/><geometry><box size="0.014 0.016 0.07"/></geometry></collision>
  </link>
  <joint name="pad_r_mount" type="fixed">
    <parent link="finger_r"/><child link="pad_r"/>
    <origin xyz="0.004 0 0.071" rpy="0 0 0"/>
  </joint>
  <link name="pad_r">
    <contact><lateral_friction value="1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.002 0 0"/><mass value="0.01"/><inertia ixx="6.43333e-07" ixy="0" ixz="0" iyy="4.93333e-07" iyz="0" izz="1.76667e-07"/></inertial>
    <visual><origin xyz="-0.002 0 0"/><geometry><box size="0.004 0.014 0.024"/></geometry><material name="m_pad_r"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><origin xyz="-0.002 0 0"/><geometry><box size="0.004 0.014 0.024"/></geometry></collision>
  </link>
</robot>
