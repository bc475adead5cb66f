<?xml version="1.0"?>
<!-- Go2 + ARX X5 reference robot of anchor, GENERATED from
     anchor/robots/go2_arx/constants.py by anchor.robots.go2_arx.model.write_urdf();
     do not edit. Primitive shapes only; no upstream URDF or mesh is copied. -->
<robot name="go2_arx">
  <link name="base">
  </link>
  <link name="trunk">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="6.921"/><inertia ixx="1.254e-02" ixy="0" ixz="0" iyy="8.912e-02" iyz="0" izz="8.667e-02"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.3762 0.0935 0.114"/></geometry></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.3762 0.0935 0.114"/></geometry></collision>
  </link>
  <joint name="trunk_joint" type="fixed">
    <parent link="base"/><child link="trunk"/>
    <origin xyz="0 0 0.288373" rpy="0 0 0"/>
  </joint>
  <link name="head">
    <visual><origin xyz="0.285 0 0.01" rpy="1.570796 0 0"/><geometry><cylinder radius="0.05" length="0.09"/></geometry></visual>
    <collision><origin xyz="0.285 0 0.01" rpy="1.570796 0 0"/><geometry><cylinder radius="0.05" length="0.09"/></geometry></collision>
    <visual><origin xyz="0.293 0 -0.06" rpy="0 0 0"/><geometry><sphere radius="0.047"/></geometry></visual>
    <collision><origin xyz="0.293 0 -0.06" rpy="0 0 0"/><geometry><sphere radius="0.047"/></geometry></collision>
  </link>
  <joint name="head_joint" type="fixed">
    <parent link="trunk"/><child link="head"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="arm_mount_joint" type="fixed">
    <parent link="trunk"/><child link="arm_base"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
  </joint>
  <link name="FL_hip">
    <inertial><origin xyz="0 0.01 0" rpy="0 0 0"/><mass value="0.678"/><inertia ixx="4.520e-04" ixy="0" ixz="0" iyy="4.520e-04" iyz="0" izz="7.232e-04"/></inertial>
    <visual><origin xyz="0 0.08 0" rpy="1.570796 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></visual>
    <collision><origin xyz="0 0.08 0" rpy="1.570796 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></collision>
  </link>
  <joint name="FL_hip_joint" type="fixed">
    <parent link="trunk"/><child link="FL_hip"/>
    <origin xyz="0.1934 0.0465 0" rpy="0 0 0"/>
  </joint>
  <link name="FL_thigh">
    <inertial><origin xyz="0 0 -0.1065" rpy="0 0 0"/><mass value="1.152"/><inertia ixx="4.413e-03" ixy="0" ixz="0" iyy="4.466e-03" iyz="0" izz="1.686e-04"/></inertial>
    <visual><origin xyz="0 0 -0.1065" rpy="0 0 0"/><geometry><box size="0.034 0.0245 0.213"/></geometry></visual>
    <collision><origin xyz="0 0 -0.1065" rpy="0 0 0"/><geometry><box size="0.034 0.0245 0.213"/></geometry></collision>
  </link>
  <joint name="FL_thigh_joint" type="fixed">
    <parent link="FL_hip"/><child link="FL_thigh"/>
    <origin xyz="0 0.0955 0" rpy="0 0.9 0"/>
  </joint>
  <link name="FL_calf">
    <inertial><origin xyz="0 0 -0.1065" rpy="0 0 0"/><mass value="0.194"/><inertia ixx="7.444e-04" ixy="0" ixz="0" iyy="7.444e-04" iyz="0" izz="2.186e-05"/></inertial>
    <visual><origin xyz="0 0 -0.0955" rpy="0 0 0"/><geometry><cylinder radius="0.013" length="0.191"/></geometry></visual>
    <collision><origin xyz="0 0 -0.0955" rpy="0 0 0"/><geometry><cylinder radius="0.013" length="0.191"/></geometry></collision>
    <visual><origin xyz="-0.002 0 -0.213" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry></visual>
    <collision><origin xyz="-0.002 0 -0.213" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry></collision>
  </link>
  <joint name="FL_calf_joint" type="fixed">
    <parent link="FL_thigh"/><child link="FL_calf"/>
    <origin xyz="0 0 -0.213" rpy="0 -1.8 0"/>
  </joint>
  <link name="FR_hip">
    <inertial><origin xyz="0 -0.01 0" rpy="0 0 0"/><mass value="0.678"/><inertia ixx="4.520e-04" ixy="0" ixz="0" iyy="4.520e-04" iyz="0" izz="7.232e-04"/></inertial>
    <visual><origin xyz="0 -0.08 0" rpy="1.570796 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></visual>
    <collision><origin xyz="0 -0.08 0" rpy="1.570796 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></collision>
  </link>
  <joint name="FR_hip_joint" type="fixed">
    <parent link="trunk"/><child link="FR_hip"/>
    <origin xyz="0.1934 -0.0465 0" rpy="0 0 0"/>
  </joint>
  <link name="FR_thigh">
    <inertial><origin xyz="0 0 -0.1065" rpy="0 0 0"/><mass value="1.152"/><inertia ixx="4.413e-03" ixy="0" ixz="0" iyy="4.466e-03" iyz="0" izz="1.686e-04"/></inertial>
    <visual><origin xyz="0 0 -0.1065" rpy="0 0 0"/><geometry><box size="0.034 0.0245 0.213"/></geometry></visual>
    <collision><origin xyz="0 0 -0.1065" rpy="0 0 0"/><geometry><box size="0.034 0.0245 0.213"/></geometry></collision>
  </link>
  <joint name="FR_thigh_joint" type="fixed">
    <parent link="FR_hip"/><child link="FR_thigh"/>
    <origin xyz="0 -0.0955 0" rpy="0 0.9 0"/>
  </joint>
  <link name="FR_calf">
    <inertial><origin xyz="0 0 -0.1065" rpy="0 0 0"/><mass value="0.194"/><inertia ixx="7.444e-04" ixy="0" ixz="0" iyy="7.444e-04" iyz="0" izz="2.186e-05"/></inertial>
    <visual><origin xyz="0 0 -0.0955" rpy="0 0 0"/><geometry><cylinder radius="0.013" length="0.191"/></geometry></visual>
    <collision><origin xyz="0 0 -0.0955" rpy="0 0 0"/><geometry><cylinder radius="0.013" length="0.191"/></geometry></collision>
    <visual><origin xyz="-0.002 0 -0.213" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry></visual>
    <collision><origin xyz="-0.002 0 -0.213" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry></collision>
  </link>
  <joint name="FR_calf_joint" type="fixed">
    <parent link="FR_thigh"/><child link="FR_calf"/>
    <origin xyz="0 0 -0.213" rpy="0 -1.8 0"/>
  </joint>
  <link name="RL_hip">
    <inertial><origin xyz="0 0.01 0" rpy="0 0 0"/><mass value="0.678"/><inertia ixx="4.520e-04" ixy="0" ixz="0" iyy="4.520e-04" iyz="0" izz="7.232e-04"/></inertial>
    <visual><origin xyz="0 0.08 0" rpy="1.570796 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></visual>
    <collision><origin xyz="0 0.08 0" rpy="1.570796 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></collision>
  </link>
  <joint name="RL_hip_joint" type="fixed">
    <parent link="trunk"/><child link="RL_hip"/>
    <origin xyz="-0.1934 0.0465 0" rpy="0 0 0"/>
  </joint>
  <link name="RL_thigh">
    <inertial><origin xyz="0 0 -0.1065" rpy="0 0 0"/><mass value="1.152"/><inertia ixx="4.413e-03" ixy="0" ixz="0" iyy="4.466e-03" iyz="0" izz="1.686e-04"/></inertial>
    <visual><origin xyz="0 0 -0.1065" rpy="0 0 0"/><geometry><box size="0.034 0.0245 0.213"/></geometry></visual>
    <collision><origin xyz="0 0 -0.1065" rpy="0 0 0"/><geometry><box size="0.034 0.0245 0.213"/></geometry></collision>
  </link>
  <joint name="RL_thigh_joint" type="fixed">
    <parent link="RL_hip"/><child link="RL_thigh"/>
    <origin xyz="0 0.0955 0" rpy="0 0.9 0"/>
  </joint>
  <link name="RL_calf">
    <inertial><origin xyz="0 0 -0.1065" rpy="0 0 0"/><mass value="0.194"/><inertia ixx="7.444e-04" ixy="0" ixz="0" iyy="7.444e-04" iyz="0" izz="2.186e-05"/></inertial>
    <visual><origin xyz="0 0 -0.0955" rpy="0 0 0"/><geometry><cylinder radius="0.013" length="0.191"/></geometry></visual>
    <collision><origin xyz="0 0 -0.0955" rpy="0 0 0"/><geometry><cylinder radius="0.013" length="0.191"/></geometry></collision>
    <visual><origin xyz="-0.002 0 -0.213" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry></visual>
    <collision><origin xyz="-0.002 0 -0.213" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry></collision>
  </link>
  <joint name="RL_calf_joint" type="fixed">
    <parent link="RL_thigh"/><child link="RL_calf"/>
    <origin xyz="0 0 -0.213" rpy="0 -1.8 0"/>
  </joint>
  <link name="RR_hip">
    <inertial><origin xyz="0 -0.01 0" rpy="0 0 0"/><mass value="0.678"/><inertia ixx="4.520e-04" ixy="0" ixz="0" iyy="4.520e-04" iyz="0" izz="7.232e-04"/></inertial>
    <visual><origin xyz="0 -0.08 0" rpy="1.570796 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></visual>
    <collision><origin xyz="0 -0.08 0" rpy="1.570796 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></collision>
  </link>
  <joint name="RR_hip_joint" type="fixed">
    <parent link="trunk"/><child link="RR_hip"/>
    <origin xyz="-0.1934 -0.0465 0" rpy="0 0 0"/>
  </joint>
  <link name="RR_thigh">
    <inertial><origin xyz="0 0 -0.1065" rpy="0 0 0"/><mass value="1.152"/><inertia ixx="4.413e-03" ixy="0" ixz="0" iyy="4.466e-03" iyz="0" izz="1.686e-04"/></inertial>
    <visual><origin xyz="0 0 -0.1065" rpy="0 0 0"/><geometry><box size="0.034 0.0245 0.213"/></geometry></visual>
    <collision><origin xyz="0 0 -0.1065" rpy="0 0 0"/><geometry><box size="0.034 0.0245 0.213"/></geometry></collision>
  </link>
  <joint name="RR_thigh_joint" type="fixed">
    <parent link="RR_hip"/><child link="RR_thigh"/>
    <origin xyz="0 -0.0955 0" rpy="0 0.9 0"/>
  </joint>
  <link name="RR_calf">
    <inertial><origin xyz="0 0 -0.1065" rpy="0 0 0"/><mass value="0.194"/><inertia ixx="7.444e-04" ixy="0" ixz="0" iyy="7.444e-04" iyz="0" izz="2.186e-05"/></inertial>
    <visual><origin xyz="0 0 -0.0955" rpy="0 0 0"/><geometry><cylinder radius="0.013" length="0.191"/></geometry></visual>
    <collision><origin xyz="0 0 -0.0955" rpy="0 0 0"/><geometry><cylinder radius="0.013" length="0.191"/></geometry></collision>
    <visual><origin xyz="-0.002 0 -0.213" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry></visual>
    <collision><origin xyz="-0.002 0 -0.213" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry></collision>
  </link>
  <joint name="RR_calf_joint" type="fixed">
    <parent link="RR_thigh"/><child link="RR_calf"/>
    <origin xyz="0 0 -0.213" rpy="0 -1.8 0"/>
  </joint>
  <link name="arm_base">
    <inertial><origin xyz="0 0 0.03125" rpy="0 0 0"/><mass value="0.428"/><inertia ixx="2.677e-04" ixy="0" ixz="0" iyy="2.677e-04" iyz="0" izz="2.568e-04"/></inertial>
    <visual><origin xyz="0 0 0.03125" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.0625"/></geometry></visual>
    <collision><origin xyz="0 0 0.03125" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.0625"/></geometry></collision>
  </link>
  <link name="arm_link1">
    <inertial><origin xyz="0.00775 0 0.02875" rpy="0 0 0"/><mass value="0.064"/><inertia ixx="5.008e-05" ixy="0" ixz="0" iyy="3.651e-05" iyz="0" izz="5.133e-05"/></inertial>
    <visual><origin xyz="0.00775 0 0.02875" rpy="0 0 0"/><geometry><box size="0.0595 0.078 0.0575"/></geometry></visual>
    <collision><origin xyz="0.00775 0 0.02875" rpy="0 0 0"/><geometry><box size="0.0595 0.078 0.0575"/></geometry></collision>
  </link>
  <link name="arm_link2">
    <inertial><origin xyz="-0.132 0 0" rpy="0 0 0"/><mass value="1.165"/><inertia ixx="6.990e-04" ixy="0" ixz="0" iyy="7.116e-03" iyz="0" izz="7.116e-03"/></inertial>
    <visual><origin xyz="-0.132 0 0" rpy="0 1.570796 0"/><geometry><cylinder radius="0.03" length="0.264"/></geometry></visual>
    <collision><origin xyz="-0.132 0 0" rpy="0 1.570796 0"/><geometry><cylinder radius="0.03" length="0.264"/></geometry></collision>
  </link>
  <link name="arm_link3">
    <inertial><origin xyz="0.1225 0 -0.028" rpy="0 0 0"/><mass value="0.546"/><inertia ixx="3.276e-04" ixy="0" ixz="0" iyy="3.038e-03" iyz="0" izz="3.038e-03"/></inertial>
    <visual><origin xyz="0.1225 0 -0.028" rpy="0 1.795507 0"/><geometry><cylinder radius="0.03" length="0.251319"/></geometry></visual>
    <collision><origin xyz="0.1225 0 -0.028" rpy="0 1.795507 0"/><geometry><cylinder radius="0.03" length="0.251319"/></geometry></collision>
  </link>
  <link name="arm_link4">
    <inertial><origin xyz="0.041 0 -0.0345" rpy="0 0 0"/><mass value="0.081"/><inertia ixx="9.895e-05" ixy="0" ixz="0" iyy="1.638e-04" iyz="0" izz="1.168e-04"/></inertial>
    <visual><origin xyz="0.041 0 -0.0345" rpy="0 0 0"/><geometry><box size="0.116 0.062 0.104"/></geometry></visual>
    <collision><origin xyz="0.041 0 -0.0345" rpy="0 0 0"/><geometry><box size="0.116 0.062 0.104"/></geometry></collision>
  </link>
  <link name="arm_link5">
    <inertial><origin xyz="0 0 0.0585" rpy="0 0 0"/><mass value="0.655"/><inertia ixx="9.068e-04" ixy="0" ixz="0" iyy="9.068e-04" iyz="0" izz="4.196e-04"/></inertial>
    <visual><origin xyz="0 0 0.0585" rpy="0 0 0"/><geometry><cylinder radius="0.031" length="0.113"/></geometry></visual>
    <collision><origin xyz="0 0 0.0585" rpy="0 0 0"/><geometry><cylinder radius="0.031" length="0.113"/></geometry></collision>
  </link>
  <link name="arm_link6">
    <inertial><origin xyz="0.042 0 0" rpy="0 0 0"/><mass value="0.451"/><inertia ixx="1.273e-03" ixy="0" ixz="0" iyy="4.005e-04" iyz="0" izz="1.403e-03"/></inertial>
    <visual><origin xyz="0.042 0 0" rpy="0 0 0"/><geometry><box size="0.084 0.174 0.06"/></geometry></visual>
    <collision><origin xyz="0.042 0 0" rpy="0 0 0"/><geometry><box size="0.084 0.174 0.06"/></geometry></collision>
  </link>
  <link name="finger_left">
    <inertial><origin xyz="0.0357 0.006 0" rpy="0 0 0"/><mass value="0.065"/><inertia ixx="5.655e-06" ixy="0" ixz="0" iyy="3.249e-05" iyz="0" izz="2.839e-05"/></inertial>
    <visual><origin xyz="0.0357 0.006 0" rpy="0 0 0"/><geometry><box size="0.0714 0.012 0.03"/></geometry></visual>
    <collision><origin xyz="0.0357 0.006 0" rpy="0 0 0"/><geometry><box size="0.0714 0.012 0.03"/></geometry></collision>
  </link>
  <link name="finger_right">
    <inertial><origin xyz="0.0357 -0.006 0" rpy="0 0 0"/><mass value="0.065"/><inertia ixx="5.655e-06" ixy="0" ixz="0" iyy="3.249e-05" iyz="0" izz="2.839e-05"/></inertial>
    <visual><origin xyz="0.0357 -0.006 0" rpy="0 0 0"/><geometry><box size="0.0714 0.012 0.03"/></geometry></visual>
    <collision><origin xyz="0.0357 -0.006 0" rpy="0 0 0"/><geometry><box size="0.0714 0.012 0.03"/></geometry></collision>
  </link>
  <link name="camera_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.072"/><inertia ixx="5.235e-05" ixy="0" ixz="0" iyy="7.500e-06" iyz="0" izz="5.235e-05"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.025 0.09 0.025"/></geometry></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.025 0.09 0.025"/></geometry></collision>
  </link>
  <link name="camera">
  </link>
  <link name="ee">
  </link>
  <joint name="joint1" type="revolute">
    <parent link="arm_base"/><child link="arm_link1"/>
    <origin xyz="0 0 0.0603" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="2.618" effort="30" velocity="5"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="arm_link1"/><child link="arm_link2"/>
    <origin xyz="0.02 0 0.0402" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.05" upper="3.5" effort="40" velocity="5"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="arm_link2"/><child link="arm_link3"/>
    <origin xyz="-0.264 0 0" rpy="-3.141593 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="3.2" effort="30" velocity="5.5"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="arm_link3"/><child link="arm_link4"/>
    <origin xyz="0.245 0 -0.056" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.55" effort="15" velocity="5.5"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="arm_link4"/><child link="arm_link5"/>
    <origin xyz="0.06575 -0.001 -0.0825" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.57" upper="1.57" effort="10" velocity="5"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="arm_link5"/><child link="arm_link6"/>
    <origin xyz="0.02845 0 0.0825" rpy="-3.141593 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="5"/>
  </joint>
  <joint name="finger_left_joint" type="prismatic">
    <parent link="arm_link6"/><child link="finger_left"/>
    <origin xyz="0.0866 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.044" effort="1.5" velocity="0.3"/>
  </joint>
  <joint name="finger_right_joint" type="prismatic">
    <parent link="arm_link6"/><child link="finger_right"/>
    <origin xyz="0.0866 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.044" effort="1.5" velocity="0.3"/>
    <mimic joint="finger_left_joint" multiplier="1" offset="0"/>
  </joint>
  <joint name="ee_joint" type="fixed">
    <parent link="arm_link6"/><child link="ee"/>
    <origin xyz="0.145 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="camera_joint" type="fixed">
    <parent link="arm_link6"/><child link="camera_link"/>
    <origin xyz="0.03 0 0.0475" rpy="0 0.25 0"/>
  </joint>
  <joint name="camera_optical_joint" type="fixed">
    <parent link="camera_link"/><child link="camera"/>
    <origin xyz="0.0125 0 0" rpy="-1.570796 0 -1.570796"/>
  </joint>
</robot>
