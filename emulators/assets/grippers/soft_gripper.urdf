<?xml version="1.0"?>
<robot name="soft_gripper">
  <link name="palm">
    <contact><lateral_friction value="1.1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0"/><mass value="0.7"/><inertia ixx="0.000525" ixy="0" ixz="0" iyy="0.0034125" iyz="0" izz="0.0038325"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.24 0.09 0.03"/></geometry><material name="m_palm"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.24 0.09 0.03"/></geometry></collision>
  </link>
  <joint name="jaw_l" type="prismatic">
    <parent link="palm"/><child link="finger_l"/>
    <origin xyz="-0.072 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.07" effort="50" velocity="0.5"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="finger_l">
    <contact><lateral_friction value="1.1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.005 0.025 0.05"/><mass value="0.05"/><inertia ixx="2.41667e-05" ixy="0" ixz="0" iyy="2.08333e-05" iyz="0" izz="4.16667e-06"/></inertial>
    <visual><origin xyz="-0.005 0.025 0.05"/><geometry><box size="0.01 0.03 0.07"/></geometry><material name="m_finger_l"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="-0.005 0.025 0.05"/><geometry><box size="0.01 0.03 0.07"/></geometry></collision>
  </link>
  <joint name="pad_l_mount" type="fixed">
    <parent link="finger_l"/><child link="pad_l"/>
    <origin xyz="0.002 0.025 0.056" rpy="0 0 0"/>
  </joint>
  <link name="pad_l">
    <contact><lateral_friction value="1.1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.001 0 0"/><mass value="0.003"/><inertia ixx="7.94e-07" ixy="0" ixz="0" iyy="6.26e-07" iyz="0" izz="1.7e-07"/></inertial>
    <visual><origin xyz="-0.001 0 0"/><geometry><box size="0.002 0.026 0.05"/></geometry><material name="m_pad_l"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><origin xyz="-0.001 0 0"/><geometry><box size="0.002 0.026 0.05"/></geometry></collision>
  </link>
  <joint name="soft_l" type="revolute">
    <parent link="finger_l"/><child link="softfinger_l"/>
    <origin xyz="-0.012 -0.025 0.015" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.2" effort="3" velocity="6"/>
    <dynamics damping="0.02" friction="0"/>
  </joint>
  <link name="softfinger_l">
    <contact><lateral_friction value="1.1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.006 0 0.045"/><mass value="0.04"/><inertia ixx="3.23333e-05" ixy="0" ixz="0" iyy="2.748e-05" iyz="0" izz="5.81333e-06"/></inertial>
    <visual><origin xyz="-0.006 0 0.045"/><geometry><box size="0.012 0.04 0.09"/></geometry><material name="m_softfinger_l"><color rgba="0.3 0.7 0.9 1"/></material></visual>
    <collision><origin xyz="-0.006 0 0.045"/><geometry><box size="0.012 0.04 0.09"/></geometry></collision>
  </link>
  <joint name="bubbles_l_mount" type="fixed">
    <parent link="softfinger_l"/><child link="bubbles_l"/>
    <origin xyz="0.004 0 0.054" rpy="0 0 0"/>
  </joint>
  <link name="bubbles_l">
    <contact><lateral_friction value="1.1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.002 0 0"/><mass value="0.002"/><inertia ixx="4.74667e-07" ixy="0" ixz="0" iyy="4.53333e-07" iyz="0" izz="2.66667e-08"/></inertial>
    <visual><origin xyz="-0.002 0 0"/><geometry><box size="0.004 0.012 0.052"/></geometry><material name="m_bubbles_l"><color rgba="0.9 0.9 0.2 1"/></material></visual>
    <collision><origin xyz="-0.002 0 0"/><geometry><box size="0.004 0.012 0.052"/></geometry></collision>
  </link>
  <joint name="jaw_r" type="prismatic">
    <parent link="palm"/><child link="finger_r"/>
    <origin xyz="0.072 0 0" rpy="0 0 3.14159"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.07" effort="50" velocity="0.5"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="finger_r">
    <contact><lateral_friction value="1.1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.005 -0.025 0.05"/><mass value="0.05"/><inertia ixx="2.41667e-05" ixy="0" ixz="0" iyy="2.08333e-05" iyz="0" izz="4.16667e-06"/></inertial>
    <visual><origin xyz="-0.005 -0.025 0.05"/><geometry><box size="0.01 0.03 0.07"/></geometry><material name="m_finger_r"><color rgba="0.6 0.6 0.65 1"/></material></visual>
    <collision><origin xyz="-0.005 -0.025 0.05"/><geometry><box size="0.01 0.03 0.07"/></geometry></collision>
  </link>
  <joint name="pad_r_mount" type="fixed">
    <parent link="finger_r"/><child link="pad_r"/>
    <origin xyz="0.002 -0.025 0.056" rpy="0 0 0"/>
  </joint>
  <link name="pad_r">
    <contact><lateral_friction value="1.1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.001 0 0"/><mass value="0.003"/><inertia ixx="7.94e-07" ixy="0" ixz="0" iyy="6.26e-07" iyz="0" izz="1.7e-07"/></inertial>
    <visual><origin xyz="-0.001 0 0"/><geometry><box size="0.002 0.026 0.05"/></geometry><material name="m_pad_r"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><origin xyz="-0.001 0 0"/><geometry><box size="0.002 0.026 0.05"/></geometry></collision>
  </link>
  <joint name="soft_r" type="revolute">
    <parent link="finger_r"/><child link="softfinger_r"/>
    <origin xyz="-0.012 0.025 0.015" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.2" effort="3" velocity="6"/>
    <dynamics damping="0.02" friction="0"/>
  </joint>
  <link name="softfinger_r">
    <contact><lateral_friction value="1.1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.006 0 0.045"/><mass value="0.04"/><inertia ixx="3.23333e-05" ixy="0" ixz="0" iyy="2.748e-05" iyz="0" izz="5.81333e-06"/></inertial>
    <visual><origin xyz="-0.006 0 0.045"/><geometry><box size="0.012 0.04 0.09"/></geometry><material name="m_softfinger_r"><color rgba="0.3 0.7 0.9 1"/></material></visual>
    <collision><origin xyz="-0.006 0 0.045"/><geometry><box size="0.012 0.04 0.09"/></geometry></collision>
  </link>
  <joint name="bubbles_r_mount" type="fixed">
    <parent link="softfinger_r"/><child link="bubbles_r"/>
    <origin xyz="0.004 0 0.054" rpy="0 0 0"/>
  </joint>
  <link name="bubbles_r">
    <contact><lateral_friction value="1.1"/><spinning_friction value="0.001"/></contact>
    <inertial><origin xyz="-0.002 0 0"/><mass value="0.002"/><inertia ixx="4.74667e-07" ixy="0" ixz="0" iyy="4.53333e-07" iyz="0" izz="2.66667e-08"/></inertial>
    <visual><origin xyz="-0.002 0 0"/><geometry><box size="0.004 0.012 0.052"/></geometry><material name="m_bubbles_r"><color rgba="0.9 0.9 0.2 1"/></material></visual>
    <collision><origin xyz="-0.002 0 0"/><geometry><box size="0.004 0.012 0.052"/></geometry></collision>
  </link>
</robot>
