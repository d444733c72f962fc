<!--
  LimX Dynamics P1 point-foot biped (LimX model PF_P441C), written for vmts from LimX's public
  robot description (github limxdynamics/robot-description, pointfoot/PF_P441C: urdf/robot.urdf,
  xml/robot.xml, xacro/) and the paper's Table "Parameters Setup".
  Joint order everywhere: abad_L, hip_L, knee_L, abad_R, hip_R, knee_R.

  Robot geoms are in geom group 1, thigh and shank capsules in group 2 (terrain: group 0), so ray
  casts can select the terrain and the legs the depth camera sees.
  Collision filtering: robot geoms have contype=2 / conaffinity=1 and the ground has
  contype=1 / conaffinity=2, so the robot touches the ground but never itself.
  Actuators are MuJoCo position servos with kp=40, kv=2 and a force range of +-80 N m: this is
  the paper's PD law tau = Kp (q_target - q) - Kd qdot, evaluated by the engine at every 5 ms
  physics step. Per-env gains are written into actuator_gainprm / actuator_biasprm.

  Where this model differs from LimX's description, and why (LimX's values first):
  | quantity | LimX | here | why |
  | abad_R origin y | -0.1005 (since July 2025; +-0.1095 before) | -0.1005 | the current PF_P441C |
  | thigh collision y, L / R | -0.02 / +0.02 | -0.02 / +0.02 | the same (it was flipped here) |
  | IMU link mass | 0.01 kg, in the base | 0.01 kg, in the base (9.577 kg) | the same |
  | right foot mass, com x | 0.176 kg, +0.001363 (urdf, xml) | 0.197 kg, -0.001363 | LimX's own xacro gives 0.197 / -0.001363 on both sides and its URDF's left foot too; the right foot's mass and flipped com sign match no mirror of it |
  | foot products of inertia | ixz 6.5e-6 | dropped | below 0.1% of the foot's own moments |
  | thigh / shank geoms | cylinders | capsules of the same radius and half-length | capsule-ground contacts are closed form in MuJoCo, cheaper than cylinders; the caps add 3.5 / 1.5 cm at each end, inside the link |
  | friction, margin | 0.6, 0.001 | 1.0, 0 | friction is randomized over 0.2-1.6 in training (EnvCfg.randomization); no margin: contacts only at penetration |
  | self-collision | enabled (26 geom pairs) | none | no pair touches in the gaits trained; each pair costs a collision test every step |
  | actuators | torque motors (PD in the controller), ctrlrange +-80 | position servos kp 40 kv 2, forcerange +-80 | the same PD law and torque clamp, integrated implicitly: stable at 5 ms |
  | timestep, integrator | 1 ms, Euler, 100 / 50 iterations | 5 ms, implicitfast, 10 / 20 | the training's cost; a sim-to-sim check runs LimX's settings |
  | joint velocity limit | 15 rad/s (urdf) | not in the MJCF | kept as P1.velocity_limit_rad_s for the reward |
-->
<mujoco model="p1">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" iterations="10" ls_iterations="20" cone="pyramidal"/>

  <default>
    <joint armature="0.01" damping="0.01" frictionloss="0"/>
    <geom group="1" contype="2" conaffinity="1" condim="3" friction="1.0 0.005 0.0001" rgba="0.35 0.38 0.42 1"/>
    <position kp="40" kv="2" forcerange="-80 80" inheritrange="0"/>
    <site rgba="1 0 0 0.2" group="4"/>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.70">
      <freejoint name="root"/>
      <inertial pos="0.0281935 0.00460718 0.00936821" mass="9.577"
                fullinertia="0.136701 0.111198 0.098252 -0.000114 0.029870 0.000178"/>
      <geom name="base" type="box" size="0.125 0.13 0.09" pos="0.01 0 0.10"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <site name="base_touch" type="box" size="0.135 0.14 0.10" pos="0.01 0 0.10"/>
      <site name="d435i" pos="0.11567 0.0267 -0.09531" euler="0 1.0638 0" size="0.01"/>

      <body name="abad_L" pos="0.039 0.1095 -0.08725">
        <joint name="abad_L" axis="1 0 0" range="-0.38397 1.39626"/>
        <inertial pos="-0.067703 0.044697 0.000863" mass="1.560"
                  fullinertia="0.001629 0.002582 0.002248 0.000404 -0.0000223 -0.000006"/>
        <geom name="abad_L" type="cylinder" size="0.05 0.025" pos="-0.08 0 0" euler="1.5708 0 0"/>
        <site name="abad_L_touch" type="cylinder" size="0.06 0.035" pos="-0.08 0 0" euler="1.5708 0 0"/>
        <body name="hip_L" pos="-0.077 0.0205 0">
          <joint name="hip_L" axis="0 1 0" range="-1.012291 1.396263"/>
          <inertial pos="-0.031048 -0.047035 -0.04462" mass="2.388"
                    fullinertia="0.020018 0.026990 0.010518 0.001831 -0.010976 0.002516"/>
          <geom name="thigh_L" group="2" type="capsule" size="0.035 0.09" pos="-0.10 -0.02 -0.14" euler="0 0.53 0"/>
          <site name="thigh_L_touch" type="capsule" size="0.045 0.10" pos="-0.10 -0.02 -0.14" euler="0 0.53 0"/>
          <body name="knee_L" pos="-0.150 -0.0205 -0.25981">
            <joint name="knee_L" axis="0 -1 0" range="-0.872665 1.361357"/>
            <inertial pos="0.05738 0.00164 -0.090403" mass="0.496"
                      fullinertia="0.002549 0.003636 0.001161 -0.0000029 0.001577 0.000001"/>
            <geom name="shank_L" group="2" type="capsule" size="0.015 0.13" pos="0.078 0 -0.12" euler="0 -0.55 0"/>
            <site name="shank_L_touch" type="capsule" size="0.025 0.11" pos="0.070 0 -0.105" euler="0 -0.55 0"/>
            <body name="foot_L" pos="0.150 0 -0.25981">
              <inertial pos="-0.001363 -0.000005 0.006305" mass="0.197"
                        diaginertia="0.000107 0.000110 0.0000818"/>
              <geom name="foot_L" type="sphere" size="0.032" rgba="0.1 0.1 0.1 1"/>
              <site name="foot_L" pos="0 0 0" size="0.042"/>
            </body>
          </body>
        </body>
      </body>

      <body name="abad_R" pos="0.039 -0.1005 -0.08725">
        <joint name="abad_R" axis="1 0 0" range="-1.39626 0.38397"/>
        <inertial pos="-0.067703 -0.044697 0.000863" mass="1.560"
                  fullinertia="0.001629 0.002582 0.002248 -0.000404 -0.0000223 0.000006"/>
        <geom name="abad_R" type="cylinder" size="0.05 0.025" pos="-0.08 0 0" euler="1.5708 0 0"/>
        <site name="abad_R_touch" type="cylinder" size="0.06 0.035" pos="-0.08 0 0" euler="1.5708 0 0"/>
        <body name="hip_R" pos="-0.077 -0.0205 0">
          <joint name="hip_R" axis="0 -1 0" range="-1.396263 1.012291"/>
          <inertial pos="-0.031048 0.047035 -0.04462" mass="2.388"
                    fullinertia="0.020018 0.026990 0.010518 -0.001831 -0.010976 -0.002516"/>
          <geom name="thigh_R" group="2" type="capsule" size="0.035 0.09" pos="-0.10 0.02 -0.14" euler="0 0.53 0"/>
          <site name="thigh_R_touch" type="capsule" size="0.045 0.10" pos="-0.10 0.02 -0.14" euler="0 0.53 0"/>
          <body name="knee_R" pos="-0.150 0.0205 -0.25981">
            <joint name="knee_R" axis="0 1 0" range="-1.361357 0.872665"/>
            <inertial pos="0.05738 -0.00164 -0.090403" mass="0.496"
                      fullinertia="0.002549 0.003636 0.001161 0.0000029 0.001577 -0.000001"/>
            <geom name="shank_R" group="2" type="capsule" size="0.015 0.13" pos="0.078 0 -0.12" euler="0 -0.55 0"/>
            <site name="shank_R_touch" type="capsule" size="0.025 0.11" pos="0.070 0 -0.105" euler="0 -0.55 0"/>
            <body name="foot_R" pos="0.150 0 -0.25981">
              <inertial pos="-0.001363 0.000005 0.006305" mass="0.197"
                        diaginertia="0.000107 0.000110 0.0000818"/>
              <geom name="foot_R" type="sphere" size="0.032" rgba="0.1 0.1 0.1 1"/>
              <site name="foot_R" pos="0 0 0" size="0.042"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="abad_L" joint="abad_L"/>
    <position name="hip_L" joint="hip_L"/>
    <position name="knee_L" joint="knee_L"/>
    <position name="abad_R" joint="abad_R"/>
    <position name="hip_R" joint="hip_R"/>
    <position name="knee_R" joint="knee_R"/>
  </actuator>

  <!-- Sensor order matters: vmts.sim reads them by name through model.sensor_adr. -->
  <sensor>
    <framequat name="base_quat" objtype="site" objname="imu"/>
    <gyro name="base_ang_vel" site="imu"/>
    <velocimeter name="base_lin_vel" site="imu"/>
    <framepos name="foot_L_pos" objtype="site" objname="foot_L"/>
    <framepos name="foot_R_pos" objtype="site" objname="foot_R"/>
    <framelinvel name="foot_L_vel" objtype="site" objname="foot_L"/>
    <framelinvel name="foot_R_vel" objtype="site" objname="foot_R"/>
    <touch name="foot_L_force" site="foot_L"/>
    <touch name="foot_R_force" site="foot_R"/>
    <touch name="base_contact" site="base_touch"/>
    <touch name="abad_L_contact" site="abad_L_touch"/>
    <touch name="abad_R_contact" site="abad_R_touch"/>
    <touch name="thigh_L_contact" site="thigh_L_touch"/>
    <touch name="thigh_R_contact" site="thigh_R_touch"/>
    <touch name="shank_L_contact" site="shank_L_touch"/>
    <touch name="shank_R_contact" site="shank_R_touch"/>
    <actuatorfrc name="tau_abad_L" actuator="abad_L"/>
    <actuatorfrc name="tau_hip_L" actuator="hip_L"/>
    <actuatorfrc name="tau_knee_L" actuator="knee_L"/>
    <actuatorfrc name="tau_abad_R" actuator="abad_R"/>
    <actuatorfrc name="tau_hip_R" actuator="hip_R"/>
    <actuatorfrc name="tau_knee_R" actuator="knee_R"/>
    <!-- Leg capsules, for the depth camera's view of the robot's own legs. -->
    <framepos name="thigh_L_pos" objtype="geom" objname="thigh_L"/>
    <framepos name="shank_L_pos" objtype="geom" objname="shank_L"/>
    <framepos name="thigh_R_pos" objtype="geom" objname="thigh_R"/>
    <framepos name="shank_R_pos" objtype="geom" objname="shank_R"/>
    <framezaxis name="thigh_L_axis" objtype="geom" objname="thigh_L"/>
    <framezaxis name="shank_L_axis" objtype="geom" objname="shank_L"/>
    <framezaxis name="thigh_R_axis" objtype="geom" objname="thigh_R"/>
    <framezaxis name="shank_R_axis" objtype="geom" objname="shank_R"/>
  </sensor>
</mujoco>
