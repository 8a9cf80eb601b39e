<mujoco model="salamander">
  <!-- Salamander-like quadruped: 3 yaw spine joints, 4 legs x 4 joints, Dynamixel XM430-class servos.
       Joint limits, servo ids and directions live in robot.yaml and are applied at load time.
       Every number is explained in README.md beside this file. -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0025" integrator="implicitfast" cone="elliptic" impratio="5">
    <!-- One robot on a static floor is one constraint island: finding it each step only costs
         time (5 % of a walking step); the states are the same bit for bit (README.md). -->
    <flag island="disable"/>
  </option>

  <default>
    <default class="servo">
      <joint type="hinge" damping="0.65" armature="0.0125" frictionloss="0.06"/>
      <position kp="30" forcerange="-3.0 3.0" inheritrange="0"/>
    </default>
    <default class="link">
      <geom contype="2" conaffinity="1" rgba="0.25 0.45 0.3 1" friction="0.8 0.01 0.001"/>
    </default>
    <default class="foot">
      <geom contype="2" conaffinity="1" rgba="0.1 0.1 0.1 1" friction="1.0 0.02 0.002"
            solref="0.005 1" solimp="0.9 0.95 0.001"/>
    </default>
  </default>

  <worldbody>
    <body name="trunk" pos="0 0 0.13">
      <freejoint name="root"/>
      <site name="trunk" size="0.01" rgba="0 0 1 1"/>
      <geom name="trunk_geom" type="box" size="0.05 0.055 0.03" mass="0.55" class="link"/>
      <body name="front_girdle" pos="0.05 0 0">
        <joint name="spine_1" axis="0 0 1" class="servo"/>
        <geom name="front_girdle_geom" type="box" pos="0.07 0 0" size="0.07 0.055 0.028" mass="0.40" class="link"/>
        <geom name="head_geom" type="ellipsoid" pos="0.17 0 0" size="0.045 0.04 0.025" mass="0.05" class="link"/>
      <body name="LF_upper" pos="0.12 0.07 0">
        <joint name="LF_yaw" axis="0 0 -1" class="servo"/>
        <joint name="LF_roll" axis="1 0 0" class="servo"/>
        <joint name="LF_twist" axis="0 1 0" class="servo"/>
        <site name="LF_shoulder" size="0.006" rgba="1 1 0 1"/>
        <geom name="LF_upper_geom" type="capsule" fromto="0 0 0 0 0.1 0" size="0.018" mass="0.20" class="link"/>
        <body name="LF_lower" pos="0 0.1 0">
          <joint name="LF_knee" axis="-1 0 0" class="servo"/>
          <geom name="LF_lower_geom" type="capsule" fromto="0 0 0 0 0.13 0" size="0.011" mass="0.05" class="link"/>
          <geom name="LF_foot_geom" type="sphere" pos="0 0.13 0" size="0.012" mass="0.01" class="foot"/>
          <site name="LF_foot" pos="0 0.13 0" size="0.008" rgba="1 0 0 1"/>
        </body>
      </body>
      <body name="RF_upper" pos="0.12 -0.07 0">
        <joint name="RF_yaw" axis="0 0 1" class="servo"/>
        <joint name="RF_roll" axis="-1 0 0" class="servo"/>
        <joint name="RF_twist" axis="0 -1 0" class="servo"/>
        <site name="RF_shoulder" size="0.006" rgba="1 1 0 1"/>
        <geom name="RF_upper_geom" type="capsule" fromto="0 0 0 0 -0.1 0" size="0.018" mass="0.20" class="link"/>
        <body name="RF_lower" pos="0 -0.1 0">
          <joint name="RF_knee" axis="1 0 0" class="servo"/>
          <geom name="RF_lower_geom" type="capsule" fromto="0 0 0 0 -0.13 0" size="0.011" mass="0.05" class="link"/>
          <geom name="RF_foot_geom" type="sphere" pos="0 -0.13 0" size="0.012" mass="0.01" class="foot"/>
          <site name="RF_foot" pos="0 -0.13 0" size="0.008" rgba="1 0 0 1"/>
        </body>
      </body>
      </body>
      <body name="mid_rear" pos="-0.05 0 0">
        <joint name="spine_2" axis="0 0 1" class="servo"/>
        <geom name="mid_rear_geom" type="box" pos="-0.035 0 0" size="0.035 0.05 0.027" mass="0.25" class="link"/>
        <body name="hind_girdle" pos="-0.07 0 0">
          <joint name="spine_3" axis="0 0 1" class="servo"/>
          <geom name="hind_girdle_geom" type="box" pos="-0.05 0 0" size="0.05 0.055 0.028" mass="0.40" class="link"/>
          <geom name="tail_geom" type="capsule" fromto="-0.10 0 0 -0.25 0 0" size="0.015" mass="0.05" class="link"/>
      <body name="LH_upper" pos="-0.05 0.07 0">
        <joint name="LH_yaw" axis="0 0 -1" class="servo"/>
        <joint name="LH_roll" axis="1 0 0" class="servo"/>
        <joint name="LH_twist" axis="0 1 0" class="servo"/>
        <site name="LH_shoulder" size="0.006" rgba="1 1 0 1"/>
        <geom name="LH_upper_geom" type="capsule" fromto="0 0 0 0 0.1 0" size="0.018" mass="0.20" class="link"/>
        <body name="LH_lower" pos="0 0.1 0">
          <joint name="LH_knee" axis="-1 0 0" class="servo"/>
          <geom name="LH_lower_geom" type="capsule" fromto="0 0 0 0 0.13 0" size="0.011" mass="0.05" class="link"/>
          <geom name="LH_foot_geom" type="sphere" pos="0 0.13 0" size="0.012" mass="0.01" class="foot"/>
          <site name="LH_foot" pos="0 0.13 0" size="0.008" rgba="1 0 0 1"/>
        </body>
      </body>
      <body name="RH_upper" pos="-0.05 -0.07 0">
        <joint name="RH_yaw" axis="0 0 1" class="servo"/>
        <joint name="RH_roll" axis="-1 0 0" class="servo"/>
        <joint name="RH_twist" axis="0 -1 0" class="servo"/>
        <site name="RH_shoulder" size="0.006" rgba="1 1 0 1"/>
        <geom name="RH_upper_geom" type="capsule" fromto="0 0 0 0 -0.1 0" size="0.018" mass="0.20" class="link"/>
        <body name="RH_lower" pos="0 -0.1 0">
          <joint name="RH_knee" axis="1 0 0" class="servo"/>
          <geom name="RH_lower_geom" type="capsule" fromto="0 0 0 0 -0.13 0" size="0.011" mass="0.05" class="link"/>
          <geom name="RH_foot_geom" type="sphere" pos="0 -0.13 0" size="0.012" mass="0.01" class="foot"/>
          <site name="RH_foot" pos="0 -0.13 0" size="0.008" rgba="1 0 0 1"/>
        </body>
      </body>
        </body>
      </body>
    </body>
  </worldbody>

  <keyframe>
    <key name="home" qpos="0 0 0.1254 1 0 0 0  0  0 0 0 1.06  0 0 0 1.06  0 0  0 0 0 1.06  0 0 0 1.06" ctrl="0 0 0  0 0 0 1.06  0 0 0 1.06  0 0 0 1.06  0 0 0 1.06"/>
  </keyframe>

  <actuator>
    <position name="spine_1" joint="spine_1" class="servo"/>
    <position name="spine_2" joint="spine_2" class="servo"/>
    <position name="spine_3" joint="spine_3" class="servo"/>
    <position name="LF_yaw" joint="LF_yaw" class="servo"/>
    <position name="LF_roll" joint="LF_roll" class="servo"/>
    <position name="LF_twist" joint="LF_twist" class="servo"/>
    <position name="LF_knee" joint="LF_knee" class="servo"/>
    <position name="RF_yaw" joint="RF_yaw" class="servo"/>
    <position name="RF_roll" joint="RF_roll" class="servo"/>
    <position name="RF_twist" joint="RF_twist" class="servo"/>
    <position name="RF_knee" joint="RF_knee" class="servo"/>
    <position name="LH_yaw" joint="LH_yaw" class="servo"/>
    <position name="LH_roll" joint="LH_roll" class="servo"/>
    <position name="LH_twist" joint="LH_twist" class="servo"/>
    <position name="LH_knee" joint="LH_knee" class="servo"/>
    <position name="RH_yaw" joint="RH_yaw" class="servo"/>
    <position name="RH_roll" joint="RH_roll" class="servo"/>
    <position name="RH_twist" joint="RH_twist" class="servo"/>
    <position name="RH_knee" joint="RH_knee" class="servo"/>
  </actuator>

  <sensor>
    <framepos name="trunk_pos" objtype="site" objname="trunk"/>
    <framequat name="trunk_quat" objtype="site" objname="trunk"/>
  </sensor>
</mujoco>
