<?xml version="1.0"?>
<!--
  Mitsubishi Heavy Industries PA10-7C, 7-DOF redundant arm, for amsip_pin.

  Kinematics (SPEC section 1): base->shoulder 0.317 m, shoulder->elbow 0.450 m,
  elbow->wrist 0.480 m, wrist->hand 0.070 m. Arm straight up along +z at q = 0.
  S1, S3, E2, W2 turn about their parent's +z; S2, E1, W1 about +y, so a positive S2
  tips the arm toward +x. Limits [deg]: S1 177, S2 94, S3 174, E1 137, E2 255, W1 165, W2 255.

  Named frames: shoulder (origin of S2), elbow (origin of E1), wrist (origin of W1),
  hand (0.07 m past W2).

  Geometry: primitives only (cylinders, spheres), radii 0.06-0.08 m; no mesh files.

  Inertial data are APPROXIMATE, for later dynamics only, not identified parameters:
  the MHI catalogue weight of the PA10-7C arm is about 40 kg with its base; the moving
  links below total 24.5 kg, split roughly in proportion to each link's housing volume,
  with the inertia of a solid cylinder of the link's visual size (I = m(3r^2+L^2)/12,
  m r^2/2) about the cylinder's centre.  Velocity limits are the catalogue's order of
  magnitude (1 rad/s for S1-E1, 2 rad/s for the wrist joints).
-->
<robot name="pa10">
  <material name="grey"><color rgba="0.85 0.85 0.85 1"/></material>
  <material name="blue"><color rgba="0.20 0.35 0.75 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.0135417" ixy="0" ixz="0" iyy="0.0135417" iyz="0" izz="0.025"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.05"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.05"/></geometry>
    </collision>
  </link>
  <joint name="S1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0892327760" upper="3.0892327760" velocity="1.0" effort="200"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.1585" rpy="0 0 0"/>
      <mass value="9.0"/>
      <inertia ixx="0.0897668" ixy="0" ixz="0" iyy="0.0897668" iyz="0" izz="0.0288"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1585" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.317"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1585" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.317"/></geometry>
    </collision>
  </link>
  <joint name="S2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.317" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6406094969" upper="1.6406094969" velocity="1.0" effort="200"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.0100042" ixy="0" ixz="0" iyy="0.0100042" iyz="0" izz="0.014175"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.1"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.1"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.09"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.09"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_joint" type="fixed">
    <parent link="link2"/>
    <child link="shoulder"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="shoulder"/>
  <joint name="S3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0368728985" upper="3.0368728985" velocity="1.0" effort="100"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.225" rpy="0 0 0"/>
      <mass value="5.5"/>
      <inertia ixx="0.09955" ixy="0" ixz="0" iyy="0.09955" iyz="0" izz="0.013475"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.45"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.45"/></geometry>
    </collision>
  </link>
  <joint name="E1" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0.45" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.3911010752" upper="2.3911010752" velocity="1.0" effort="100"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00426667" ixy="0" ixz="0" iyy="0.00426667" iyz="0" izz="0.0064"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.08"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.08"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
    </collision>
  </link>
  <joint name="elbow_joint" type="fixed">
    <parent link="link4"/>
    <child link="elbow"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="elbow"/>
  <joint name="E2" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.4505895926" upper="4.4505895926" velocity="2.0" effort="30"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.24" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.0603" ixy="0" ixz="0" iyy="0.0603" iyz="0" izz="0.0054"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.24" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.48"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.24" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.48"/></geometry>
    </collision>
  </link>
  <joint name="W1" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.48" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.8797932658" upper="2.8797932658" velocity="2.0" effort="30"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.00140833" ixy="0" ixz="0" iyy="0.00140833" iyz="0" izz="0.0021125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.065"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.065"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
    </collision>
  </link>
  <joint name="wrist_joint" type="fixed">
    <parent link="link6"/>
    <child link="wrist"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="wrist"/>
  <joint name="W2" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.4505895926" upper="4.4505895926" velocity="2.0" effort="10"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.035" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000404167" ixy="0" ixz="0" iyy="0.000404167" iyz="0" izz="0.0004"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.035" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.07"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.035" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.07"/></geometry>
    </collision>
  </link>
  <joint name="hand_joint" type="fixed">
    <parent link="link7"/>
    <child link="hand"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/>
  </joint>
  <link name="hand"/>
</robot>
