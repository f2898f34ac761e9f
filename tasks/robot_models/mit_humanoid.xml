<!--
  MIT Humanoid with fixed arms, 10 actuated leg joints, authored for this project from the published
  facts collected in /work/shared/reference/robots.md section 3.5 (the upstream URDFs carry no
  asset licence, so none of them is used). Not derived from any external model file.

  Joints per leg, left leg then right: hip_yaw (z, mirrored sign), hip_abad (x), hip_pitch (y),
  knee (y), ankle (y). Arms are bodies without joints (welded to the base).
  Documented: joint frames (hip_yaw at (0, +-0.082, 0) pitched -0.1745; hip_abad at
  (-0.06435, 0, -0.07499) pitched +0.4363; hip_pitch at (0.08837, -+0.00284, -0.01385) pitched
  -0.2618; knee at (-0.01306, 0, -0.24916); ankle 0.2785 below the knee; shoulder at
  (0.01911, +-0.17608, 0.30392), upper arm 0.1025 + 0.1575, forearm to hand 0.27), link masses
  (total 24.27 kg), joint ranges (pbrs: +-6.28, knee 0..3, ankle +-1.5), torque limits
  (34/34/72/144/68 N m, as actuatorfrcrange = Newton joint effort limits), rotor inertias as
  joint armature, base collision box 0.15 x 0.3 x 0.35 at (0.023, 0, 0.08), leg capsules r 0.035,
  foot boxes 0.17 x 0.02 x 0.05 m.
  Approximate / chosen: inertias are those of solid primitives at the documented masses. Centres of
  mass are not documented: the base COM is put at x = 0.06 (box centre 0.023) and the thigh COM
  0.008 ahead of the thigh axis, and the welded arms are pitched 0.8 rad forward
  (elbow 90 deg, forearm forward), so that the whole-body COM lies above the ankle axes at the pbrs
  default pose (hip_pitch -0.2, knee 0.25, others 0). The foot box is centred below the ankle,
  0.019 m down and pitched -0.05 rad so it is level at that pose, which puts the base
  0.690 m above the ground (documented computed contact height 0.69). With Kp 30 / Kd 5 alone
  the pose is not a stable equilibrium (it tips after ~3.5 s); a policy has to balance it.
-->
<mujoco model="mit_humanoid">
  <compiler angle="radian" autolimits="true" inertiafromgeom="auto"/>
  <default>
    <joint type="hinge" limited="true" damping="0"/>
    <geom friction="1 0.005 0.0001"/>
  </default>
  <worldbody>
    <body name="base" pos="0 0 0.75">
      <freejoint name="root"/>
      <inertial pos="0.06 0 0.08" mass="7.954" diaginertia="0.140852 0.0961108 0.0745687"/>
      <geom name="base" type="box" size="0.075 0.15 0.175" pos="0.023 0 0.08"/>

    <!-- left leg -->
    <body name="left_hip_yaw" pos="0 0.082 0" euler="0 -0.1745 0">
      <inertial pos="-0.032 0 -0.0375" mass="0.843" diaginertia="0.0005901 0.0005901 0.0006744"/>
      <joint name="left_hip_yaw" axis="0 0 1" range="-6.28 6.28" actuatorfrcrange="-34 34" armature="0.01188"/>
      <body name="left_hip_abad" pos="-0.06435 0 -0.07499" euler="0 0.4363 0">
        <inertial pos="0.044 0 -0.007" mass="1.2" diaginertia="0.0015 0.00124 0.00124"/>
        <joint name="left_hip_abad" axis="1 0 0" range="-6.28 6.28" actuatorfrcrange="-34 34" armature="0.01188"/>
        <body name="left_upper_leg" pos="0.08837 -0.00284 -0.01385" euler="0 -0.2618 0">
          <inertial pos="0.008 0 -0.08" mass="2.635" diaginertia="0.0104302 0.0104302 0.00329375"/>
          <joint name="left_hip_pitch" axis="0 1 0" range="-6.28 6.28" actuatorfrcrange="-72 72" armature="0.0198"/>
          <geom name="left_upper_leg" type="capsule" size="0.035 0.085" pos="0 0 -0.125"/>
          <body name="left_lower_leg" pos="-0.01306 0 -0.24916">
            <inertial pos="0 0 -0.14" mass="0.346" diaginertia="0.00204171 0.00204171 0.000150909"/>
            <joint name="left_knee" axis="0 1 0" range="0 3" actuatorfrcrange="-144 144" armature="0.0792"/>
            <geom name="left_lower_leg" type="capsule" size="0.035 0.09" pos="0 0 -0.14"/>
            <body name="left_foot" pos="0 0 -0.2785">
              <inertial pos="0 0 -0.019" mass="0.28" diaginertia="6.76667e-05 0.000732667 0.000683667"/>
              <joint name="left_ankle" axis="0 1 0" range="-1.5 1.5" actuatorfrcrange="-68 68" armature="0.04752"/>
              <geom name="left_foot" type="box" size="0.085 0.01 0.025" pos="0 0 -0.019" euler="0 -0.05 0"/>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- right leg -->
    <body name="right_hip_yaw" pos="0 -0.082 0" euler="0 -0.1745 0">
      <inertial pos="-0.032 0 -0.0375" mass="0.843" diaginertia="0.0005901 0.0005901 0.0006744"/>
      <joint name="right_hip_yaw" axis="0 0 -1" range="-6.28 6.28" actuatorfrcrange="-34 34" armature="0.01188"/>
      <body name="right_hip_abad" pos="-0.06435 0 -0.07499" euler="0 0.4363 0">
        <inertial pos="0.044 0 -0.007" mass="1.2" diaginertia="0.0015 0.00124 0.00124"/>
        <joint name="right_hip_abad" axis="1 0 0" range="-6.28 6.28" actuatorfrcrange="-34 34" armature="0.01188"/>
        <body name="right_upper_leg" pos="0.08837 0.00284 -0.01385" euler="0 -0.2618 0">
          <inertial pos="0.008 0 -0.08" mass="2.635" diaginertia="0.0104302 0.0104302 0.00329375"/>
          <joint name="right_hip_pitch" axis="0 1 0" range="-6.28 6.28" actuatorfrcrange="-72 72" armature="0.0198"/>
          <geom name="right_upper_leg" type="capsule" size="0.035 0.085" pos="0 0 -0.125"/>
          <body name="right_lower_leg" pos="-0.01306 0 -0.24916">
            <inertial pos="0 0 -0.14" mass="0.346" diaginertia="0.00204171 0.00204171 0.000150909"/>
            <joint name="right_knee" axis="0 1 0" range="0 3" actuatorfrcrange="-144 144" armature="0.0792"/>
            <geom name="right_lower_leg" type="capsule" size="0.035 0.09" pos="0 0 -0.14"/>
            <body name="right_foot" pos="0 0 -0.2785">
              <inertial pos="0 0 -0.019" mass="0.28" diaginertia="6.76667e-05 0.000732667 0.000683667"/>
              <joint name="right_ankle" axis="0 1 0" range="-1.5 1.5" actuatorfrcrange="-68 68" armature="0.04752"/>
              <geom name="right_foot" type="box" size="0.085 0.01 0.025" pos="0 0 -0.019" euler="0 -0.05 0"/>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- left arm: no joints (welded); upper arm pitched forward, elbow bent 90 deg -->
    <body name="left_shoulder" pos="0.01911 0.17608 0.30392" euler="0 -0.8 0">
      <inertial pos="0 0 0" mass="0.789" diaginertia="0.0005523 0.0006312 0.0005523"/>
      <body name="left_shoulder_2">
        <inertial pos="0 0 -0.05" mass="0.801" diaginertia="0.0006408 0.0005607 0.0005607"/>
        <body name="left_upper_arm" pos="0 0 -0.1025">
          <inertial pos="0 0 -0.08" mass="0.906" diaginertia="0.002171 0.002171 0.000387315"/>
          <geom name="left_upper_arm" type="capsule" size="0.025 0.07" pos="0 0 -0.08"/>
          <body name="left_lower_arm" pos="0 0 -0.1575">
            <inertial pos="0.12 0 0" mass="0.348" diaginertia="0.000105643 0.00164368 0.00164368"/>
            <geom name="left_lower_arm" type="capsule" size="0.025 0.1" pos="0.13 0 0" quat="0.7071068 0 0.7071068 0"/>
            <body name="left_hand" pos="0.27 0 0">
              <inertial pos="0 0 0" mass="0.01" diaginertia="2.5e-06 2.5e-06 2.5e-06"/>
              <geom name="left_hand" type="sphere" size="0.03"/>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- right arm: no joints (welded); upper arm pitched forward, elbow bent 90 deg -->
    <body name="right_shoulder" pos="0.01911 -0.17608 0.30392" euler="0 -0.8 0">
      <inertial pos="0 0 0" mass="0.789" diaginertia="0.0005523 0.0006312 0.0005523"/>
      <body name="right_shoulder_2">
        <inertial pos="0 0 -0.05" mass="0.801" diaginertia="0.0006408 0.0005607 0.0005607"/>
        <body name="right_upper_arm" pos="0 0 -0.1025">
          <inertial pos="0 0 -0.08" mass="0.906" diaginertia="0.002171 0.002171 0.000387315"/>
          <geom name="right_upper_arm" type="capsule" size="0.025 0.07" pos="0 0 -0.08"/>
          <body name="right_lower_arm" pos="0 0 -0.1575">
            <inertial pos="0.12 0 0" mass="0.348" diaginertia="0.000105643 0.00164368 0.00164368"/>
            <geom name="right_lower_arm" type="capsule" size="0.025 0.1" pos="0.13 0 0" quat="0.7071068 0 0.7071068 0"/>
            <body name="right_hand" pos="0.27 0 0">
              <inertial pos="0 0 0" mass="0.01" diaginertia="2.5e-06 2.5e-06 2.5e-06"/>
              <geom name="right_hand" type="sphere" size="0.03"/>
            </body>
          </body>
        </body>
      </body>
    </body>
    </body>
  </worldbody>
</mujoco>
