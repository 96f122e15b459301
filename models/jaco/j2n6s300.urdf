<?xml version="1.0"?>
<!-- Kinova Jaco 2, six joints, three fingers (j2n6s300), written for dishbot from the published
     kinematic facts in shared/notes/jaco.md (joint origins, DH lengths, masses, centres of mass).
     Geometry is primitive: capsules along each link, cylinders for the actuator rings.
     Inertias: solid-cylinder formulas about the given centres of mass (the published finger
     inertias are implausible). Velocity and effort limits are conservative choices: Kinova
     publishes neither in the sources we had (30 N m for j1-j3, 10 N m for the wrist,
     0.8-1.0 rad/s); finger effort is capped low (0.3 N m) so that fingers do not crush or sink
     into objects. Each distal link collides through three spheres along its length (several
     contact points per finger hold a cup without letting it pivot about one point).
     Joint zero pose follows the Drake/ROS convention of jaco.md (with the
     3.1415 terms on j2 and j3). -->
<robot name="j2n6s300">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.1255" rpy="0 0 0"/>
      <mass value="0.46784"/>
      <inertia ixx="0.00119477" ixy="0" ixz="0" iyy="0.00119477" iyz="0" izz="0.00119477"/>
    </inertial>
    <visual name="base_visual_0">
      <origin xyz="0 0 0.078375" rpy="0 -0 0"/>
      <geometry><cylinder radius="0.045" length="0.15675"/></geometry>
      <material name="m_base_0"><color rgba="0.18 0.18 0.2 1"/></material>
    </visual>
    <collision name="base_collision_0">
      <origin xyz="0 0 0.078375" rpy="0 -0 0"/>
      <geometry><cylinder radius="0.045" length="0.15675"/></geometry>
    </collision>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="0 -0.002 -0.0605" rpy="0 0 0"/>
      <mass value="0.7477"/>
      <inertia ixx="0.00120854" ixy="0" ixz="0" iyy="0.00120854" iyz="0" izz="0.00120854"/>
    </inertial>
    <visual name="link_1_visual_0">
      <origin xyz="0 0.0008 -0.059375" rpy="-3.12812 -0 0"/>
      <geometry><cylinder radius="0.042" length="0.11876"/></geometry>
      <material name="m_link_1_0"><color rgba="0.18 0.18 0.2 1"/></material>
    </visual>
    <collision name="link_1_collision_0">
      <origin xyz="0 0.0008 -0.059375" rpy="-3.12812 -0 0"/>
      <geometry><capsule radius="0.042" length="0.11876"/></geometry>
    </collision>
    <visual name="link_1_visual_1">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.048" length="0.0924"/></geometry>
      <material name="m_link_1_1"><color rgba="0.55 0.57 0.6 1"/></material>
    </visual>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="0 -0.2065 -0.01" rpy="0 0 0"/>
      <mass value="0.99"/>
      <inertia ixx="0.0142642" ixy="0" ixz="0" iyy="0.0142642" iyz="0" izz="0.0142642"/>
    </inertial>
    <visual name="link_2_visual_0">
      <origin xyz="0 -0.205 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.04" length="0.41000"/></geometry>
      <material name="m_link_2_0"><color rgba="0.18 0.18 0.2 1"/></material>
    </visual>
    <collision name="link_2_collision_0">
      <origin xyz="0 -0.205 0" rpy="1.5708 0 0"/>
      <geometry><capsule radius="0.04" length="0.41000"/></geometry>
    </collision>
    <visual name="link_2_visual_1">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.046" length="0.0880"/></geometry>
      <material name="m_link_2_1"><color rgba="0.55 0.57 0.6 1"/></material>
    </visual>
  </link>
  <link name="link_3">
    <inertial>
      <origin xyz="0 0.081 -0.0086" rpy="0 0 0"/>
      <mass value="0.6763"/>
      <inertia ixx="0.00263634" ixy="0" ixz="0" iyy="0.00263634" iyz="0" izz="0.00263634"/>
    </inertial>
    <visual name="link_3_visual_0">
      <origin xyz="0 0.10365 -0.0057" rpy="1.62573 -0 3.14159"/>
      <geometry><cylinder radius="0.035" length="0.20761"/></geometry>
      <material name="m_link_3_0"><color rgba="0.18 0.18 0.2 1"/></material>
    </visual>
    <collision name="link_3_collision_0">
      <origin xyz="0 0.10365 -0.0057" rpy="1.62573 -0 3.14159"/>
      <geometry><capsule radius="0.035" length="0.20761"/></geometry>
    </collision>
    <visual name="link_3_visual_1">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.041" length="0.0770"/></geometry>
      <material name="m_link_3_1"><color rgba="0.55 0.57 0.6 1"/></material>
    </visual>
  </link>
  <link name="link_4">
    <inertial>
      <origin xyz="0 -0.037 -0.0642" rpy="0 0 0"/>
      <mass value="0.1785"/>
      <inertia ixx="0.000121754" ixy="0" ixz="0" iyy="0.000121754" iyz="0" izz="0.000121754"/>
    </inertial>
    <visual name="link_4_visual_0">
      <origin xyz="0 -0.018515 -0.03207" rpy="2.61801 -0 0"/>
      <geometry><cylinder radius="0.03" length="0.07406"/></geometry>
      <material name="m_link_4_0"><color rgba="0.18 0.18 0.2 1"/></material>
    </visual>
    <collision name="link_4_collision_0">
      <origin xyz="0 -0.018515 -0.03207" rpy="2.61801 -0 0"/>
      <geometry><capsule radius="0.03" length="0.07406"/></geometry>
    </collision>
    <visual name="link_4_visual_1">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.036" length="0.0660"/></geometry>
      <material name="m_link_4_1"><color rgba="0.55 0.57 0.6 1"/></material>
    </visual>
  </link>
  <link name="link_5">
    <inertial>
      <origin xyz="0 -0.037 -0.0642" rpy="0 0 0"/>
      <mass value="0.1785"/>
      <inertia ixx="0.000121754" ixy="0" ixz="0" iyy="0.000121754" iyz="0" izz="0.000121754"/>
    </inertial>
    <visual name="link_5_visual_0">
      <origin xyz="0 -0.018515 -0.03207" rpy="2.61801 -0 0"/>
      <geometry><cylinder radius="0.03" length="0.07406"/></geometry>
      <material name="m_link_5_0"><color rgba="0.18 0.18 0.2 1"/></material>
    </visual>
    <collision name="link_5_collision_0">
      <origin xyz="0 -0.018515 -0.03207" rpy="2.61801 -0 0"/>
      <geometry><capsule radius="0.03" length="0.07406"/></geometry>
    </collision>
    <visual name="link_5_visual_1">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.036" length="0.0660"/></geometry>
      <material name="m_link_5_1"><color rgba="0.55 0.57 0.6 1"/></material>
    </visual>
  </link>
  <link name="link_6">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.727"/>
      <inertia ixx="0.000903479" ixy="0" ixz="0" iyy="0.000903479" iyz="0" izz="0.000903479"/>
    </inertial>
    <visual name="link_6_visual_0">
      <origin xyz="0 0 -0.0525" rpy="3.14159 -0 0"/>
      <geometry><cylinder radius="0.036" length="0.10500"/></geometry>
      <material name="m_link_6_0"><color rgba="0.18 0.18 0.2 1"/></material>
    </visual>
    <collision name="link_6_collision_0">
      <origin xyz="0 0 -0.0525" rpy="3.14159 -0 0"/>
      <geometry><capsule radius="0.036" length="0.10500"/></geometry>
    </collision>
    <visual name="link_6_visual_1">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.041999999999999996" length="0.0792"/></geometry>
      <material name="m_link_6_1"><color rgba="0.55 0.57 0.6 1"/></material>
    </visual>
    <visual name="link_6_visual_2">
      <origin xyz="0 0 -0.105" rpy="0 0 0"/>
      <geometry><cylinder radius="0.046" length="0.025"/></geometry>
      <material name="m_link_6_2"><color rgba="0.55 0.57 0.6 1"/></material>
    </visual>
    <collision name="link_6_collision_2">
      <origin xyz="0 0 -0.105" rpy="0 0 0"/>
      <geometry><cylinder radius="0.046" length="0.025"/></geometry>
    </collision>
  </link>
  <link name="finger_1">
    <inertial>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="2.5e-06" iyz="0" izz="2.5e-06"/>
    </inertial>
    <visual name="finger_1_visual_0">
      <origin xyz="0.022 -0.0015 0" rpy="1.5708 -0 1.50272"/>
      <geometry><cylinder radius="0.009" length="0.044"/></geometry>
      <material name="m_finger_1_0"><color rgba="0.55 0.57 0.6 1"/></material>
    </visual>
    <collision name="finger_1_collision_0">
      <origin xyz="0.022 -0.0015 0" rpy="1.5708 -0 1.50272"/>
      <geometry><capsule radius="0.009" length="0.044"/></geometry>
    </collision>
  </link>
  <link name="finger_1_tip">
    <inertial>
      <origin xyz="0.0187875 0.00685796 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="2e-06" iyz="0" izz="2e-06"/>
    </inertial>
    <visual name="finger_1_tip_visual_0">
      <origin xyz="0.0187875 0.00685796 0" rpy="1.5708 -0 1.9208"/>
      <geometry><cylinder radius="0.008" length="0.04"/></geometry>
      <material name="m_finger_1_tip_0"><color rgba="0.18 0.18 0.2 1"/></material>
    </visual>
    <collision name="finger_1_tip_collision_0">
      <origin xyz="0.00563624 0.00205739 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.009"/></geometry>
    </collision>
    <collision name="finger_1_tip_collision_1">
      <origin xyz="0.0187875 0.00685796 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.009"/></geometry>
    </collision>
    <collision name="finger_1_tip_collision_2">
      <origin xyz="0.0319387 0.0116585 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.009"/></geometry>
    </collision>
  </link>
  <link name="finger_2">
    <inertial>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="2.5e-06" iyz="0" izz="2.5e-06"/>
    </inertial>
    <visual name="finger_2_visual_0">
      <origin xyz="0.022 -0.0015 0" rpy="1.5708 -0 1.50272"/>
      <geometry><cylinder radius="0.009" length="0.044"/></geometry>
      <material name="m_finger_2_0"><color rgba="0.55 0.57 0.6 1"/></material>
    </visual>
    <collision name="finger_2_collision_0">
      <origin xyz="0.022 -0.0015 0" rpy="1.5708 -0 1.50272"/>
      <geometry><capsule radius="0.009" length="0.044"/></geometry>
    </collision>
  </link>
  <link name="finger_2_tip">
    <inertial>
      <origin xyz="0.0187875 0.00685796 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="2e-06" iyz="0" izz="2e-06"/>
    </inertial>
    <visual name="finger_2_tip_visual_0">
      <origin xyz="0.0187875 0.00685796 0" rpy="1.5708 -0 1.9208"/>
      <geometry><cylinder radius="0.008" length="0.04"/></geometry>
      <material name="m_finger_2_tip_0"><color rgba="0.18 0.18 0.2 1"/></material>
    </visual>
    <collision name="finger_2_tip_collision_0">
      <origin xyz="0.00563624 0.00205739 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.009"/></geometry>
    </collision>
    <collision name="finger_2_tip_collision_1">
      <origin xyz="0.0187875 0.00685796 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.009"/></geometry>
    </collision>
    <collision name="finger_2_tip_collision_2">
      <origin xyz="0.0319387 0.0116585 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.009"/></geometry>
    </collision>
  </link>
  <link name="finger_3">
    <inertial>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="2.5e-06" iyz="0" izz="2.5e-06"/>
    </inertial>
    <visual name="finger_3_visual_0">
      <origin xyz="0.022 -0.0015 0" rpy="1.5708 -0 1.50272"/>
      <geometry><cylinder radius="0.009" length="0.044"/></geometry>
      <material name="m_finger_3_0"><color rgba="0.55 0.57 0.6 1"/></material>
    </visual>
    <collision name="finger_3_collision_0">
      <origin xyz="0.022 -0.0015 0" rpy="1.5708 -0 1.50272"/>
      <geometry><capsule radius="0.009" length="0.044"/></geometry>
    </collision>
  </link>
  <link name="finger_3_tip">
    <inertial>
      <origin xyz="0.0187875 0.00685796 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="2e-06" iyz="0" izz="2e-06"/>
    </inertial>
    <visual name="finger_3_tip_visual_0">
      <origin xyz="0.0187875 0.00685796 0" rpy="1.5708 -0 1.9208"/>
      <geometry><cylinder radius="0.008" length="0.04"/></geometry>
      <material name="m_finger_3_tip_0"><color rgba="0.18 0.18 0.2 1"/></material>
    </visual>
    <collision name="finger_3_tip_collision_0">
      <origin xyz="0.00563624 0.00205739 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.009"/></geometry>
    </collision>
    <collision name="finger_3_tip_collision_1">
      <origin xyz="0.0187875 0.00685796 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.009"/></geometry>
    </collision>
    <collision name="finger_3_tip_collision_2">
      <origin xyz="0.0319387 0.0116585 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.009"/></geometry>
    </collision>
  </link>
  <link name="end_effector"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="link_1"/>
    <origin xyz="0 0 0.15675" rpy="0 3.14159 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="30" velocity="0.8"/>
    <dynamics damping="0.5"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0 0.0016 -0.11875" rpy="-1.5708 3.1415 3.14159"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.618" upper="2.613" effort="30" velocity="0.8"/>
    <dynamics damping="0.5"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="0 -0.41 0" rpy="0 3.14159 3.1415"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.618" upper="2.613" effort="30" velocity="0.8"/>
    <dynamics damping="0.5"/>
  </joint>
  <joint name="j4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0 0.2073 -0.0114" rpy="-1.5708 0 3.14159"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="10" velocity="1.0"/>
    <dynamics damping="0.5"/>
  </joint>
  <joint name="j5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0472 0 3.14159"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="10" velocity="1.0"/>
    <dynamics damping="0.5"/>
  </joint>
  <joint name="j6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0472 0 3.14159"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="10" velocity="1.0"/>
    <dynamics damping="0.5"/>
  </joint>
  <joint name="end_effector_joint" type="fixed">
    <parent link="link_6"/><child link="end_effector"/>
    <origin xyz="0 0 -0.16" rpy="3.14159265 0 0"/>
  </joint>
  <joint name="finger_1" type="revolute">
    <parent link="link_6"/><child link="finger_1"/>
    <origin xyz="0.00279 0.03126 -0.11467" rpy="-1.5708 0.64926 1.35961"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="2" effort="0.3" velocity="2"/>
    <dynamics damping="0.005"/>
  </joint>
  <joint name="finger_1_tip_joint" type="fixed">
    <parent link="finger_1"/><child link="finger_1_tip"/>
    <origin xyz="0.044 -0.003 0" rpy="0 0 0"/>
  </joint>
  <joint name="finger_2" type="revolute">
    <parent link="link_6"/><child link="finger_2"/>
    <origin xyz="0.02226 -0.02707 -0.11482" rpy="-1.5708 0.64926 -1.38614"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="2" effort="0.3" velocity="2"/>
    <dynamics damping="0.005"/>
  </joint>
  <joint name="finger_2_tip_joint" type="fixed">
    <parent link="finger_2"/><child link="finger_2_tip"/>
    <origin xyz="0.044 -0.003 0" rpy="0 0 0"/>
  </joint>
  <joint name="finger_3" type="revolute">
    <parent link="link_6"/><child link="finger_3"/>
    <origin xyz="-0.02226 -0.02707 -0.11482" rpy="-1.5708 0.64926 -1.75545"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="2" effort="0.3" velocity="2"/>
    <dynamics damping="0.005"/>
  </joint>
  <joint name="finger_3_tip_joint" type="fixed">
    <parent link="finger_3"/><child link="finger_3_tip"/>
    <origin xyz="0.044 -0.003 0" rpy="0 0 0"/>
  </joint>
  <transmission name="j1_tr" type="SimpleTransmission">
    <actuator name="j1_motor"/>
    <joint name="j1"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission name="j2_tr" type="SimpleTransmission">
    <actuator name="j2_motor"/>
    <joint name="j2"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission name="j3_tr" type="SimpleTransmission">
    <actuator name="j3_motor"/>
    <joint name="j3"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission name="j4_tr" type="SimpleTransmission">
    <actuator name="j4_motor"/>
    <joint name="j4"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission name="j5_tr" type="SimpleTransmission">
    <actuator name="j5_motor"/>
    <joint name="j5"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission name="j6_tr" type="SimpleTransmission">
    <actuator name="j6_motor"/>
    <joint name="j6"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission name="finger_1_tr" type="SimpleTransmission">
    <actuator name="finger_1_motor"/>
    <joint name="finger_1"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission name="finger_2_tr" type="SimpleTransmission">
    <actuator name="finger_2_motor"/>
    <joint name="finger_2"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission name="finger_3_tr" type="SimpleTransmission">
    <actuator name="finger_3_motor"/>
    <joint name="finger_3"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
</robot>
