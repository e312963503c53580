<?xml version="1.0"?>
<!--
  omni3: the paper's three-wheel omnidirectional robot (Xiang et al. 2011).

  Frames (REP-103): base_link x forward, y left, z up; its origin is on the robot's
  vertical axis at wheel-axle height (0.05 m above the floor).
  Body: a disk of radius 0.21 m (the 420 x 400 mm footprint rounded up), 0.63 m tall
  above the floor. Mass about 17 kg, centre of mass low (batteries and motors).

  Wheels: three omni wheels of radius 0.05 m, 120 deg apart at 0.16 m from the centre,
  at 60, 180 and 300 deg. Each joint frame has its z axis pointing radially outward: the
  wheel spins about z, the rollers roll freely along z. The collision shape is a sphere
  of the wheel radius (rolls exactly); the simulator sets anisotropic friction
  [1, 1, 0] on it, which acts in the link's inertial frame, so the inertial frame here
  is the joint frame (identity origin) and friction along z (the roller direction) is
  zero. Limits: effort = motor torque limit (N m), velocity = wheel speed limit (rad/s).

  Lasers: two 240 deg scanners (Hokuyo URG-04LX class) 0.30 m above the floor,
  laser_front at x = +0.12 m facing +x, laser_back at x = -0.12 m facing -x. Their
  fans overlap everywhere outside the robot's own disk.
-->
<robot name="omni3">
  <material name="body"><color rgba="0.75 0.75 0.78 1"/></material>
  <material name="wheel"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="laser"><color rgba="0.9 0.45 0.1 1"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.10" rpy="0 0 0"/>
      <mass value="15.0"/>
      <!-- solid cylinder r = 0.21 m, h = 0.56 m: Izz = m r^2 / 2, Ixx = m (3 r^2 + h^2) / 12 -->
      <inertia ixx="0.5573" ixy="0" ixz="0" iyy="0.5573" iyz="0" izz="0.3308"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.30" rpy="0 0 0"/>
      <geometry><cylinder radius="0.21" length="0.56"/></geometry>
      <material name="body"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.30" rpy="0 0 0"/>
      <geometry><cylinder radius="0.21" length="0.56"/></geometry>
    </collision>
  </link>

  <!-- wheel_0 at 60 deg -->
  <link name="wheel_0">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.6"/>
      <!-- disk r = 0.05 m, width 0.04 m, spinning about z -->
      <inertia ixx="0.000455" ixy="0" ixz="0" iyy="0.000455" iyz="0" izz="0.00075"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.05" length="0.04"/></geometry>
      <material name="wheel"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="wheel_0_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_0"/>
    <origin xyz="0.08 0.13856406 0" rpy="0 1.5707963267948966 1.0471975511965976"/>
    <axis xyz="0 0 1"/>
    <limit effort="6.0" velocity="16.0"/>
  </joint>

  <!-- wheel_1 at 180 deg -->
  <link name="wheel_1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.000455" ixy="0" ixz="0" iyy="0.000455" iyz="0" izz="0.00075"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.05" length="0.04"/></geometry>
      <material name="wheel"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="wheel_1_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_1"/>
    <origin xyz="-0.16 0 0" rpy="0 1.5707963267948966 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit effort="6.0" velocity="16.0"/>
  </joint>

  <!-- wheel_2 at 300 deg -->
  <link name="wheel_2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.000455" ixy="0" ixz="0" iyy="0.000455" iyz="0" izz="0.00075"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.05" length="0.04"/></geometry>
      <material name="wheel"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="wheel_2_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_2"/>
    <origin xyz="0.08 -0.13856406 0" rpy="0 1.5707963267948966 -1.0471975511965976"/>
    <axis xyz="0 0 1"/>
    <limit effort="6.0" velocity="16.0"/>
  </joint>

  <link name="laser_front">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.16"/>
      <inertia ixx="0.00008" ixy="0" ixz="0" iyy="0.00008" iyz="0" izz="0.00008"/>
    </inertial>
    <visual>
      <geometry><box size="0.05 0.05 0.07"/></geometry>
      <material name="laser"/>
    </visual>
  </link>
  <joint name="laser_front_joint" type="fixed">
    <parent link="base_link"/>
    <child link="laser_front"/>
    <origin xyz="0.12 0 0.25" rpy="0 0 0"/>
  </joint>

  <link name="laser_back">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.16"/>
      <inertia ixx="0.00008" ixy="0" ixz="0" iyy="0.00008" iyz="0" izz="0.00008"/>
    </inertial>
    <visual>
      <geometry><box size="0.05 0.05 0.07"/></geometry>
      <material name="laser"/>
    </visual>
  </link>
  <joint name="laser_back_joint" type="fixed">
    <parent link="base_link"/>
    <child link="laser_back"/>
    <origin xyz="-0.12 0 0.25" rpy="0 0 3.141592653589793"/>
  </joint>
</robot>
