<!--
  biped_gym robot: the 12-actuated-DoF torque-controlled biped of
  Sun et al., "Simulation of Disturbance Recovery Based on MPC and Whole-Body
  Dynamics Control of Biped Walking", Sensors 2020, 20(10), 2971, Table 1.

  This is the ONE model file of the project: the MuJoCo environment and the
  controller's Pinocchio model (pin.buildModelFromMJCF) both load it.

  Units: m, kg, kg*m^2, rad, N*m.

  Masses (Table 1), total 40.58 kg:
    body (waist+torso, one rigid link) 14.00
    arm   3.10 x 2 (one shoulder-pitch joint each)
    hip   2.05 x 2, thigh 3.15 x 2, shank 3.15 x 2, ankle 0.94 x 2, foot 0.90 x 2
    sole plates: massless (they carry the F/T frame, the contact spheres and the
    foot's collision box, so the F/T sensor measures every ground contact of a foot)

  Readings chosen where Table 1 is ambiguous (documented here on purpose):
  * "x 2" after the arm/leg entries means "one per side" (the masses only sum
    to the stated 40.58 kg that way). After the body entry there is only one
    body, so the body inertia is taken as listed, [0.82, 0.58, 0.28] kg m^2,
    not doubled.
  * Table 1 lists the principal moments in inconsistent axis orders (the
    thigh's smallest moment on y, the shank's on x). We keep the three
    numbers of each link and assign the smallest to the link's long axis
    (z for the vertical leg links and the hanging arms, x for the foot):
      thigh [0.017, 0.018, 0.003], shank [0.037, 0.036, 0.002],
      arm [0.133, 0.133, 0.006], foot [0.0008, 0.002, 0.002].
  * W_hip = W_foot = 0.16 m: a 0.16 m wide sole spaced 0.16 m apart would make
    the feet touch, so we read W_hip = W_foot as the lateral distance between
    the hip joints and between the nominal foot centres (0.16 m) and choose a
    sole width of 0.10 m (not in the paper). L_foot = 0.269 m is the sole
    length, with the ankle 0.119 m in front of the heel.
  * L_hip = 0.056 m: hip-roll to hip-pitch axis offset; L_ankle = 0.05 m:
    ankle-pitch to ankle-roll axis offset; H_foot = 0.061 m: ankle-roll axis
    to sole. The pitch and roll axes are therefore not coplanar, as the paper
    states. L_shoulder = 0.504 m: distance between the two shoulder joints;
    L_body = 0.459 m: torso height above the hip line; L_arm = 0.4 m.

  Joint order (= actuator order = Pinocchio joint order after the free flyer):
    right leg: hip roll, hip pitch, knee, ankle pitch, ankle roll
    left leg : hip roll, hip pitch, knee, ankle pitch, ankle roll
    arms     : right shoulder pitch, left shoulder pitch
  Sign convention: pitch joints rotate about +y (positive moves the leg
  backwards / bends the knee), roll joints about +x.

  Torque limits (N*m), chosen for a 40 kg robot walking at 6 km/h and
  absorbing 400 N pushes: hip roll 150, hip pitch 200, knee 250,
  ankle pitch 150, ankle roll 80, shoulder 60.

  Contact: four spheres (r = 5 mm) at the sole corners touch flat ground
  (condim 3); the foot's box, 5 mm above the spheres' bottoms, touches edges under
  the sole (a stair riser) and hard tilted landings; every other robot geom can touch
  the ground (used to detect falls) but never the robot itself. Robot geoms have friction 0.1 so
  the ground's friction (MuJoCo takes the element-wise max) sets mu.

  Sensors: IMU in the torso (framequat, gyro, accelerometer), a 6-axis
  force/torque sensor at each ankle mounted between the foot and its sole
  plate (so it measures the ground reaction wrench, expressed in the sole
  frame, whose origin is the sole centre below the ankle), joint encoders
  (jointpos, jointvel).
-->
<mujoco model="biped_wbc">
  <compiler angle="radian" autolimits="true"/>
  <!-- Elliptic friction cones with impratio 50: MuJoCo's soft friction otherwise lets loaded
       stance feet creep (measured: 6 cm per foot over the 10-step walk; 1.3-1.5 cm with this). -->
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="50"/>

  <default>
    <joint damping="0.1" armature="0.01" frictionloss="0"/>
    <geom contype="1" conaffinity="0" friction="0.1 0.005 0.0001" rgba="0.7 0.7 0.75 1"/>
    <site group="4"/>
    <default class="foot_contact">
      <geom type="sphere" size="0.005" condim="3" density="0" rgba="0.9 0.3 0.3 1" solref="0.005 1"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" density="0"/>
    </default>
  </default>

  <worldbody>
    <body name="waist" pos="0 0 0.8">
      <freejoint name="root"/>
      <inertial pos="0 0 0.2" mass="14.0" diaginertia="0.82 0.58 0.28"/>
      <geom name="pelvis" type="box" size="0.07 0.12 0.04" pos="0 0 0" density="0"/>
      <geom name="torso" type="box" size="0.09 0.15 0.19" pos="0 0 0.25" density="0"/>
      <geom name="head" type="sphere" size="0.08" pos="0 0 0.52" density="0"/>
      <site name="imu" pos="0 0 0.3" size="0.01"/>
      <site name="waist_push" pos="0 0 0" size="0.01"/>

      <!-- right leg -->
      <body name="r_hip" pos="0 -0.08 -0.05">
        <joint name="r_hip_roll" axis="1 0 0" range="-0.6 0.6"/>
        <inertial pos="0 0 -0.028" mass="2.05" diaginertia="0.003 0.002 0.004"/>
        <geom type="box" size="0.04 0.035 0.03" pos="0 0 -0.028" density="0" class="visual"/>
        <body name="r_thigh" pos="0 0 -0.056">
          <joint name="r_hip_pitch" axis="0 1 0" range="-2.0 1.0"/>
          <inertial pos="0 0 -0.137" mass="3.15" diaginertia="0.017 0.018 0.003"/>
          <geom name="r_thigh_geom" type="capsule" fromto="0 0 -0.03 0 0 -0.244" size="0.04" density="0"/>
          <body name="r_shank" pos="0 0 -0.274">
            <joint name="r_knee" axis="0 1 0" range="0.0 2.4"/>
            <inertial pos="0 0 -0.165" mass="3.15" diaginertia="0.037 0.036 0.002"/>
            <geom name="r_shank_geom" type="capsule" fromto="0 0 -0.03 0 0 -0.30" size="0.035" density="0"/>
            <body name="r_ankle" pos="0 0 -0.33">
              <joint name="r_ankle_pitch" axis="0 1 0" range="-1.2 1.2"/>
              <inertial pos="0 0 -0.025" mass="0.94" diaginertia="0.002 0.001 0.002"/>
              <geom type="box" size="0.03 0.03 0.025" pos="0 0 -0.025" class="visual"/>
              <body name="r_foot" pos="0 0 -0.05">
                <joint name="r_ankle_roll" axis="1 0 0" range="-0.6 0.6"/>
                <inertial pos="0.0155 0 -0.035" mass="0.90" diaginertia="0.0008 0.002 0.002"/>
                <body name="r_sole" pos="0 0 -0.061">
                  <geom name="r_foot_geom" type="box" size="0.1345 0.05 0.02" pos="0.0155 0 0.025" density="0"/>
                  <site name="r_ft" pos="0 0 0" size="0.01"/>
                  <geom name="r_toe_out" class="foot_contact" pos="0.15 -0.05 0.005"/>
                  <geom name="r_toe_in" class="foot_contact" pos="0.15 0.05 0.005"/>
                  <geom name="r_heel_out" class="foot_contact" pos="-0.119 -0.05 0.005"/>
                  <geom name="r_heel_in" class="foot_contact" pos="-0.119 0.05 0.005"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- left leg -->
      <body name="l_hip" pos="0 0.08 -0.05">
        <joint name="l_hip_roll" axis="1 0 0" range="-0.6 0.6"/>
        <inertial pos="0 0 -0.028" mass="2.05" diaginertia="0.003 0.002 0.004"/>
        <geom type="box" size="0.04 0.035 0.03" pos="0 0 -0.028" density="0" class="visual"/>
        <body name="l_thigh" pos="0 0 -0.056">
          <joint name="l_hip_pitch" axis="0 1 0" range="-2.0 1.0"/>
          <inertial pos="0 0 -0.137" mass="3.15" diaginertia="0.017 0.018 0.003"/>
          <geom name="l_thigh_geom" type="capsule" fromto="0 0 -0.03 0 0 -0.244" size="0.04" density="0"/>
          <body name="l_shank" pos="0 0 -0.274">
            <joint name="l_knee" axis="0 1 0" range="0.0 2.4"/>
            <inertial pos="0 0 -0.165" mass="3.15" diaginertia="0.037 0.036 0.002"/>
            <geom name="l_shank_geom" type="capsule" fromto="0 0 -0.03 0 0 -0.30" size="0.035" density="0"/>
            <body name="l_ankle" pos="0 0 -0.33">
              <joint name="l_ankle_pitch" axis="0 1 0" range="-1.2 1.2"/>
              <inertial pos="0 0 -0.025" mass="0.94" diaginertia="0.002 0.001 0.002"/>
              <geom type="box" size="0.03 0.03 0.025" pos="0 0 -0.025" class="visual"/>
              <body name="l_foot" pos="0 0 -0.05">
                <joint name="l_ankle_roll" axis="1 0 0" range="-0.6 0.6"/>
                <inertial pos="0.0155 0 -0.035" mass="0.90" diaginertia="0.0008 0.002 0.002"/>
                <body name="l_sole" pos="0 0 -0.061">
                  <geom name="l_foot_geom" type="box" size="0.1345 0.05 0.02" pos="0.0155 0 0.025" density="0"/>
                  <site name="l_ft" pos="0 0 0" size="0.01"/>
                  <geom name="l_toe_out" class="foot_contact" pos="0.15 0.05 0.005"/>
                  <geom name="l_toe_in" class="foot_contact" pos="0.15 -0.05 0.005"/>
                  <geom name="l_heel_out" class="foot_contact" pos="-0.119 0.05 0.005"/>
                  <geom name="l_heel_in" class="foot_contact" pos="-0.119 -0.05 0.005"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <!-- right arm -->
      <body name="r_arm" pos="0 -0.252 0.40">
        <joint name="r_shoulder_pitch" axis="0 1 0" range="-2.0 2.0"/>
        <inertial pos="0 0 -0.2" mass="3.10" diaginertia="0.133 0.133 0.006"/>
        <geom name="r_arm_geom" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.035" density="0"/>
      </body>
      <!-- left arm -->
      <body name="l_arm" pos="0 0.252 0.40">
        <joint name="l_shoulder_pitch" axis="0 1 0" range="-2.0 2.0"/>
        <inertial pos="0 0 -0.2" mass="3.10" diaginertia="0.133 0.133 0.006"/>
        <geom name="l_arm_geom" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.035" density="0"/>
      </body>

    </body>
  </worldbody>

  <actuator>
    <motor name="r_hip_roll" joint="r_hip_roll" ctrlrange="-150 150"/>
    <motor name="r_hip_pitch" joint="r_hip_pitch" ctrlrange="-200 200"/>
    <motor name="r_knee" joint="r_knee" ctrlrange="-250 250"/>
    <motor name="r_ankle_pitch" joint="r_ankle_pitch" ctrlrange="-150 150"/>
    <motor name="r_ankle_roll" joint="r_ankle_roll" ctrlrange="-80 80"/>
    <motor name="l_hip_roll" joint="l_hip_roll" ctrlrange="-150 150"/>
    <motor name="l_hip_pitch" joint="l_hip_pitch" ctrlrange="-200 200"/>
    <motor name="l_knee" joint="l_knee" ctrlrange="-250 250"/>
    <motor name="l_ankle_pitch" joint="l_ankle_pitch" ctrlrange="-150 150"/>
    <motor name="l_ankle_roll" joint="l_ankle_roll" ctrlrange="-80 80"/>
    <motor name="r_shoulder_pitch" joint="r_shoulder_pitch" ctrlrange="-60 60"/>
    <motor name="l_shoulder_pitch" joint="l_shoulder_pitch" ctrlrange="-60 60"/>
  </actuator>

  <sensor>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_acc" site="imu"/>
    <velocimeter name="imu_vel" site="imu"/>
    <force name="r_ft_force" site="r_ft"/>
    <torque name="r_ft_torque" site="r_ft"/>
    <force name="l_ft_force" site="l_ft"/>
    <torque name="l_ft_torque" site="l_ft"/>
    <jointpos name="r_hip_roll_pos" joint="r_hip_roll"/>
    <jointpos name="r_hip_pitch_pos" joint="r_hip_pitch"/>
    <jointpos name="r_knee_pos" joint="r_knee"/>
    <jointpos name="r_ankle_pitch_pos" joint="r_ankle_pitch"/>
    <jointpos name="r_ankle_roll_pos" joint="r_ankle_roll"/>
    <jointpos name="l_hip_roll_pos" joint="l_hip_roll"/>
    <jointpos name="l_hip_pitch_pos" joint="l_hip_pitch"/>
    <jointpos name="l_knee_pos" joint="l_knee"/>
    <jointpos name="l_ankle_pitch_pos" joint="l_ankle_pitch"/>
    <jointpos name="l_ankle_roll_pos" joint="l_ankle_roll"/>
    <jointpos name="r_shoulder_pitch_pos" joint="r_shoulder_pitch"/>
    <jointpos name="l_shoulder_pitch_pos" joint="l_shoulder_pitch"/>
    <jointvel name="r_hip_roll_vel" joint="r_hip_roll"/>
    <jointvel name="r_hip_pitch_vel" joint="r_hip_pitch"/>
    <jointvel name="r_knee_vel" joint="r_knee"/>
    <jointvel name="r_ankle_pitch_vel" joint="r_ankle_pitch"/>
    <jointvel name="r_ankle_roll_vel" joint="r_ankle_roll"/>
    <jointvel name="l_hip_roll_vel" joint="l_hip_roll"/>
    <jointvel name="l_hip_pitch_vel" joint="l_hip_pitch"/>
    <jointvel name="l_knee_vel" joint="l_knee"/>
    <jointvel name="l_ankle_pitch_vel" joint="l_ankle_pitch"/>
    <jointvel name="l_ankle_roll_vel" joint="l_ankle_roll"/>
    <jointvel name="r_shoulder_pitch_vel" joint="r_shoulder_pitch"/>
    <jointvel name="l_shoulder_pitch_vel" joint="l_shoulder_pitch"/>
  </sensor>
</mujoco>
