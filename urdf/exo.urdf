<?xml version="1.0"?>
<!--
  exo-testbed: 3-DoF sagittal-plane lower-limb exoskeleton (one leg).

  Single source of the model parameters. The analytic two-link model of
  Peng, Zhou & Song (2022), eq. (3)-(5), is derived from this file
  (src/model/urdf.rs); nothing else hard-codes a mass or a length.

  Frames (REP 103): x forward (walking direction), y to the robot's left,
  z up. All joint axes are 0 -1 0, i.e. normal to the sagittal plane, and a
  positive angle swings the distal segment forward (towards +x):
    hip   > 0  is hip flexion,
    knee  < 0  is knee flexion (OpenSim's knee_angle sign), knee = 0 straight,
    ankle > 0  is dorsiflexion.
  At zero angles the leg hangs straight down; theta1 = 0 is the thigh
  hanging vertically and theta2 is the shank angle relative to the thigh.

  Paper's nominal values (Section "Simulation setup"):
    m1 = 2.582 kg, m2 = 3.192 kg, l1 = 0.390 m, l2 = 0.464 m,
    d1 = 0.328 m,  d2 = 0.355 m.
  thigh: mass m1, centre of mass d1 below the hip, knee joint l1 below it.
  shank: mass m2, centre of mass d2 below the knee, ankle joint l2 below it.

  Moments of inertia (the paper gives no I1, I2). We use the slender-rod
  estimate about the centre of mass, m*l^2/12, rounded down because part of
  each link's mass is a compact motor/gearbox near the centre of mass:
    thigh: 2.582 * 0.390^2 / 12 = 0.0327  ->  I1 = 0.030 kg m^2
    shank: 3.192 * 0.464^2 / 12 = 0.0573  ->  I2 = 0.050 kg m^2
  (about the joint axis y; the other two axes are rod-like guesses too).

  Foot: a light foot plate, 0.15 kg (5 % of the shank), lumped into the
  shank for the two-link model with the parallel-axis theorem. Its centre of
  mass is on the shank axis, 0.04 m below the ankle (the heel cup and strap
  buckle behind the ankle balance the toe plate), so the lumping is exact
  with the ankle at rest.

  Joint limits: normal gait range of motion (OpenSim normal.mot: hip flexion
  -17..25 deg, knee -58..-2 deg, ankle -14..11 deg) plus a margin of
  about 15-20 deg:
    hip  -30..+45 deg, knee -75..+5 deg, ankle -25..+25 deg.

  Effort limits: Maxon EC 90 flat brushless motor (about 0.5 N m nominal,
  several N m peak) behind a 1:100 gearbox at ~75 % efficiency gives roughly
  35-40 N m continuous; we set the peak limit to 60 N m for hip and knee.
  Velocity: ~3000 rpm / 100 = 3.1 rad/s. The ankle is passive (no motor):
  its effort limit is 0 and it is not actuated.
-->
<robot name="exo">
  <material name="frame_grey"><color rgba="0.45 0.45 0.50 1"/></material>
  <material name="exo_blue"><color rgba="0.15 0.40 0.80 1"/></material>
  <material name="motor_black"><color rgba="0.10 0.10 0.10 1"/></material>
  <material name="foot_orange"><color rgba="0.90 0.50 0.10 1"/></material>

  <!-- Fixed to the world: the hip mount of the treadmill frame. -->
  <link name="frame">
    <inertial>
      <origin xyz="0 0 0.92" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
    <!-- On the outside (-y, lateral for this right leg) of the hip motor. -->
    <visual>
      <origin xyz="0 -0.075 0.92" rpy="0 0 0"/>
      <geometry><box size="0.10 0.06 0.12"/></geometry>
      <material name="frame_grey"/>
    </visual>
    <collision>
      <origin xyz="0 -0.075 0.92" rpy="0 0 0"/>
      <geometry><box size="0.10 0.06 0.12"/></geometry>
    </collision>
  </link>

  <joint name="hip" type="revolute">
    <parent link="frame"/>
    <child link="thigh"/>
    <origin xyz="0 0 0.92" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5236" upper="0.7854" effort="60" velocity="3.1"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <link name="thigh">
    <inertial>
      <origin xyz="0 0 -0.328" rpy="0 0 0"/>
      <mass value="2.582"/>
      <inertia ixx="0.030" ixy="0" ixz="0" iyy="0.030" iyz="0" izz="0.002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.195" rpy="0 0 0"/>
      <geometry><box size="0.05 0.03 0.39"/></geometry>
      <material name="exo_blue"/>
    </visual>
    <!-- The exo's bars run along the outside (-y) of the subject's limb;
         the motors sit on the outside of the bars. -->
    <visual>
      <origin xyz="0 -0.03 -0.39" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.045" length="0.03"/></geometry>
      <material name="motor_black"/>
    </visual>
    <visual>
      <origin xyz="0 -0.03 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.045" length="0.03"/></geometry>
      <material name="motor_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.195" rpy="0 0 0"/>
      <geometry><box size="0.05 0.03 0.39"/></geometry>
    </collision>
  </link>

  <joint name="knee" type="revolute">
    <parent link="thigh"/>
    <child link="shank"/>
    <origin xyz="0 0 -0.390" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.3090" upper="0.0873" effort="60" velocity="3.1"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <link name="shank">
    <inertial>
      <origin xyz="0 0 -0.355" rpy="0 0 0"/>
      <mass value="3.192"/>
      <inertia ixx="0.050" ixy="0" ixz="0" iyy="0.050" iyz="0" izz="0.002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.232" rpy="0 0 0"/>
      <geometry><box size="0.045 0.03 0.464"/></geometry>
      <material name="exo_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.232" rpy="0 0 0"/>
      <geometry><box size="0.045 0.03 0.464"/></geometry>
    </collision>
  </link>

  <joint name="ankle" type="revolute">
    <parent link="shank"/>
    <child link="foot"/>
    <origin xyz="0 0 -0.464" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.4363" upper="0.4363" effort="0" velocity="5.0"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>

  <link name="foot">
    <inertial>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0006" iyz="0" izz="0.0006"/>
    </inertial>
    <visual>
      <origin xyz="0.04 0 -0.05" rpy="0 0 0"/>
      <geometry><box size="0.24 0.09 0.02"/></geometry>
      <material name="foot_orange"/>
    </visual>
    <!-- The upright from the ankle axis down to the plate, and the ankle joint. -->
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.04 0.03 0.04"/></geometry>
      <material name="exo_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.02" length="0.04"/></geometry>
      <material name="motor_black"/>
    </visual>
    <collision>
      <origin xyz="0.04 0 -0.05" rpy="0 0 0"/>
      <geometry><box size="0.24 0.09 0.02"/></geometry>
    </collision>
  </link>
</robot>
