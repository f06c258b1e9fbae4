<?xml version="1.0"?>
<!-- A three-joint arm in the vertical plane, written for hypermorl_ros's robot-file example:
     a fixed base, shoulder, elbow and wrist pitching about y, 0.9 m of reach.  Plain URDF;
     MuJoCo compiles it (the robot file adds the motors, which URDF has no element for). -->
<robot name="arm">
  <mujoco>
    <compiler discardvisual="false" fusestatic="false" balanceinertia="true"/>
  </mujoco>
  <link name="base">
    <inertial><origin xyz="0 0 0.5"/><mass value="5.0"/>
      <inertia ixx="0.1" iyy="0.1" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.06" length="1.0"/></geometry></collision>
  </link>
  <link name="upper_arm">
    <inertial><origin xyz="0.15 0 0"/><mass value="1.0"/>
      <inertia ixx="0.001" iyy="0.0078" izz="0.0078" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.15 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.035" length="0.3"/></geometry></collision>
  </link>
  <link name="forearm">
    <inertial><origin xyz="0.15 0 0"/><mass value="0.7"/>
      <inertia ixx="0.0007" iyy="0.0055" izz="0.0055" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.15 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.03" length="0.3"/></geometry></collision>
  </link>
  <link name="hand">
    <inertial><origin xyz="0.15 0 0"/><mass value="0.4"/>
      <inertia ixx="0.0004" iyy="0.003" izz="0.003" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.15 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.025" length="0.3"/></geometry></collision>
  </link>
  <link name="fingertip">
    <inertial><origin xyz="0 0 0"/><mass value="0.05"/>
      <inertia ixx="0.00001" iyy="0.00001" izz="0.00001" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper_arm"/><origin xyz="0 0 1.0"/><axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="40" velocity="10"/><dynamics damping="0.5"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="20" velocity="10"/><dynamics damping="0.3"/>
  </joint>
  <joint name="wrist" type="revolute">
    <parent link="forearm"/><child link="hand"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="10" velocity="10"/><dynamics damping="0.2"/>
  </joint>
  <joint name="fingertip_mount" type="fixed">
    <parent link="hand"/><child link="fingertip"/><origin xyz="0.3 0 0"/>
  </joint>
</robot>
