<!--
  Agility Cassie, simplified 12-DoF tree (legged_gym layout), authored for this project from the
  published facts collected in /work/shared/reference/robots.md section 3.4. Not derived from any
  external model file.

  Joints, left leg then right: hip_abduction (roll, x), hip_rotation (yaw, z), hip_flexion (pitch),
  thigh_joint (knee), ankle_joint (tarsus), toe_joint. Pitch joints turn about -y, so a positive
  angle swings the distal link forward. All pitch links hang straight down at zero angle; the toe
  frame is pitched by 0.8 rad so the foot is level at legged_gym's default pose
  (abduction +-0.1, rotation 0, flexion 1.0, knee -1.8, ankle 1.57, toe -1.57).

  Documented: link offsets (hip roll at (0.021, +-0.135, 0); yaw 0.07 and pitch 0.09 below; knee
  0.12 along the thigh with 0.0045 lateral; tarsus 0.4348 along the shin and toe 0.408 along the
  tarsus, with 0.02 and 0.04 in-plane offsets, whose signs here are chosen, not documented), part
  masses, joint ranges
  (legged_gym tree, rad), effort limits (legged_gym 112/112/195/195/195/45 N m, as
  actuatorfrcrange, which Newton imports as the joint effort limit) and rotor armature (Menagerie;
  none is documented for the tarsus, which is passive on the real robot).
  Approximate: the parts of the closed loops the tree drops (knee and heel springs, foot crank,
  plantar and achilles rods) are lumped onto the tree links that carry them, so the total is the
  full robot's 33.31 kg (Menagerie full model ~33.3; legged_gym's tree is 30.47). Centres of mass
  and inertias are those of solid primitives (ellipsoid pelvis, cylinder motors, capsule links,
  box foot) at the documented masses. Collision shapes: pelvis capsule, thigh/shin/tarsus
  capsules, foot boxes 0.2 x 0.05 x 0.02 m (sole 0.025 m below the toe axis,
  centre 0.03 m ahead of it, rolled by -+0.1 rad so it is level at the default abduction).
  Base height with the lowest geom on z = 0 at the default pose: 0.8545 m (legged_gym: 0.855).
  With legged_gym's PD gains alone the default pose is not a stable equilibrium (it falls after
  ~3 s on a plane); a policy has to balance it.
-->
<mujoco model="cassie">
  <compiler angle="radian" autolimits="true" inertiafromgeom="auto"/>
  <default>
    <joint type="hinge" limited="true" damping="0"/>
    <default class="pitch">
      <joint axis="0 -1 0"/>
    </default>
    <geom friction="1 0.005 0.0001"/>
  </default>
  <worldbody>
    <body name="pelvis" pos="0 0 1.0">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="10.33" diaginertia="0.0646658 0.0814004 0.0762354"/>
      <geom name="pelvis" type="capsule" size="0.13 0.03" quat="0.7071068 0 0.7071068 0"/>

    <!-- left leg -->
    <body name="left_hip_roll" pos="0.021 0.135 0">
      <inertial pos="0 0 -0.035" mass="1.82" diaginertia="0.003276 0.00315467 0.00315467"/>
      <joint name="hip_abduction_left" axis="1 0 0" range="-0.2618 0.3927" actuatorfrcrange="-112 112" armature="0.038125"/>
      <body name="left_hip_yaw" pos="0 0 -0.07">
        <inertial pos="0 0 -0.045" mass="1.171" diaginertia="0.0015223 0.0015223 0.00146375"/>
        <joint name="hip_rotation_left" axis="0 0 1" range="-0.3927 0.3927" actuatorfrcrange="-112 112" armature="0.038125"/>
        <body name="left_thigh" pos="0 0 -0.09">
          <inertial pos="0.000828122 0 -0.0652448" mass="5.6767" fullinertia="0.041272 0.0414092 0.0161464 0 0.000868534 0"/>
          <joint name="hip_flexion_left" class="pitch" range="-0.8727 1.3963" actuatorfrcrange="-195 195" armature="0.09344"/>
          <geom name="left_thigh" type="capsule" size="0.08 0.06" pos="0 0 -0.06"/>
          <body name="left_shin" pos="0 0.0045 -0.12">
            <inertial pos="0.00379406 0 -0.101101" mass="1.5208" fullinertia="0.0218776 0.0222201 0.00116347 0 0.000671048 0"/>
            <joint name="thigh_joint_left" class="pitch" range="-2.8623 -0.6458" actuatorfrcrange="-195 195" armature="0.09344"/>
            <geom name="left_shin" type="capsule" size="0.03 0.19" pos="0.01 0 -0.22"/>
            <body name="left_tarsus" pos="-0.02 0 -0.4348">
              <inertial pos="-0.00369741 0 -0.172095" mass="1.1527" fullinertia="0.0157343 0.0158258 0.000604343 0 -0.000150211 0"/>
              <joint name="ankle_joint_left" class="pitch" range="0.6458 2.8623" actuatorfrcrange="-195 195"/>
              <geom name="left_tarsus" type="capsule" size="0.025 0.15" pos="-0.01 0 -0.19"/>
              <body name="left_toe" pos="-0.04 0 -0.408" euler="0 -0.8 0">
                <inertial pos="0.03 0 -0.015" mass="0.1498" diaginertia="3.62017e-05 0.000504327 0.000530542"/>
                <joint name="toe_joint_left" class="pitch" range="-2.4435 -0.5236" actuatorfrcrange="-45 45" armature="0.01225"/>
                <geom name="left_foot" type="box" size="0.1 0.025 0.01" pos="0.03 0 -0.015" quat="0.9987503 -0.04997917 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- right leg -->
    <body name="right_hip_roll" pos="0.021 -0.135 0">
      <inertial pos="0 0 -0.035" mass="1.82" diaginertia="0.003276 0.00315467 0.00315467"/>
      <joint name="hip_abduction_right" axis="1 0 0" range="-0.3927 0.2618" actuatorfrcrange="-112 112" armature="0.038125"/>
      <body name="right_hip_yaw" pos="0 0 -0.07">
        <inertial pos="0 0 -0.045" mass="1.171" diaginertia="0.0015223 0.0015223 0.00146375"/>
        <joint name="hip_rotation_right" axis="0 0 1" range="-0.3927 0.3927" actuatorfrcrange="-112 112" armature="0.038125"/>
        <body name="right_thigh" pos="0 0 -0.09">
          <inertial pos="0.000828122 0 -0.0652448" mass="5.6767" fullinertia="0.041272 0.0414092 0.0161464 0 0.000868534 0"/>
          <joint name="hip_flexion_right" class="pitch" range="-0.8727 1.3963" actuatorfrcrange="-195 195" armature="0.09344"/>
          <geom name="right_thigh" type="capsule" size="0.08 0.06" pos="0 0 -0.06"/>
          <body name="right_shin" pos="0 -0.0045 -0.12">
            <inertial pos="0.00379406 0 -0.101101" mass="1.5208" fullinertia="0.0218776 0.0222201 0.00116347 0 0.000671048 0"/>
            <joint name="thigh_joint_right" class="pitch" range="-2.8623 -0.6458" actuatorfrcrange="-195 195" armature="0.09344"/>
            <geom name="right_shin" type="capsule" size="0.03 0.19" pos="0.01 0 -0.22"/>
            <body name="right_tarsus" pos="-0.02 0 -0.4348">
              <inertial pos="-0.00369741 0 -0.172095" mass="1.1527" fullinertia="0.0157343 0.0158258 0.000604343 0 -0.000150211 0"/>
              <joint name="ankle_joint_right" class="pitch" range="0.6458 2.8623" actuatorfrcrange="-195 195"/>
              <geom name="right_tarsus" type="capsule" size="0.025 0.15" pos="-0.01 0 -0.19"/>
              <body name="right_toe" pos="-0.04 0 -0.408" euler="0 -0.8 0">
                <inertial pos="0.03 0 -0.015" mass="0.1498" diaginertia="3.62017e-05 0.000504327 0.000530542"/>
                <joint name="toe_joint_right" class="pitch" range="-2.4435 -0.5236" actuatorfrcrange="-45 45" armature="0.01225"/>
                <geom name="right_foot" type="box" size="0.1 0.025 0.01" pos="0.03 0 -0.015" quat="0.9987503 0.04997917 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    </body>
  </worldbody>
</mujoco>
