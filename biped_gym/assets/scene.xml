<!--
  biped_gym scene: the robot (biped.xml, unchanged) on the flat ground of BipedWBC-v0,
  ready to open directly in MuJoCo:

    python -m mujoco.viewer --mjcf=scene.xml
    mujoco.MjModel.from_xml_path("scene.xml"); mj_resetDataKeyframe(model, data, 0)

  From home with zero torque it steps bit for bit like the env from reset with zero actions
  (tests/test_scene.py). Pinocchio's MJCF parser (4.1) does not follow <include>: Pinocchio
  users load biped.xml (pinocchio.buildModelFromMJCF) and take the home qpos below, with
  the quaternion reordered to x y z w.

  The ground is the env's flat terrain (biped_gym/envs/terrain.py: plane at z = 0,
  friction 0.7 = the scenarios' default, priority 1 so that its friction sets mu) with the
  env's checker material and light. Keyframe "home" is robot.nominal_qpos: upright, the
  mid-point of the sole centres at x = y = 0, the bottoms of the 8 sole spheres on the
  ground (hip pitch -0.55, knee 1.1, ankle pitch -0.55 rad), zero velocity and torque.
  Without a controller the robot folds from there: the env's WBCPolicy keeps it up.
-->
<mujoco model="biped_wbc_scene">
  <include file="biped.xml"/>

  <visual>
    <headlight ambient="0.4 0.4 0.4"/>
    <global offwidth="1920" offheight="1080"/>
  </visual>

  <asset>
    <texture name="terrain_grid_tex" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.25 0.3 0.35" rgb2="0.35 0.4 0.45"/>
    <material name="terrain_grid" texture="terrain_grid_tex" texrepeat="4 4" reflectance="0.05"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" castshadow="false"/>
    <geom name="terrain_ground" type="plane" size="0 0 0.05" material="terrain_grid"
          contype="0" conaffinity="1" condim="3" priority="1" group="2"
          friction="0.7 0.005 0.0001"/>
  </worldbody>

  <keyframe>
    <!-- qpos: base xyz, base quaternion (w x y z), right leg (hip roll, hip pitch, knee,
         ankle pitch, ankle roll), left leg (same), right and left shoulder pitch -->
    <key name="home"
         qpos="0.029270484820116904 0 0.7319248113239416  1 0 0 0
               0 -0.55 1.1 -0.55 0
               0 -0.55 1.1 -0.55 0
               0 0"/>
  </keyframe>
</mujoco>
