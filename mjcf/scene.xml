<mujoco model="ssmr">
  <compiler angle="radian"/>

  <option timestep="0.001" integrator="implicitfast" cone="elliptic"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="2"/>
    </default>
    <default class="collision">
      <geom conaffinity="0" group="3"/>
    </default>
  </default>

  <asset>
    <texture type="2d" colorspace="auto" name="ground_grid" builtin="checker" rgb1="0.58 0.58 0.54" rgb2="0.48 0.48 0.45" width="256" height="256"/>
    <material name="ground_grid" texture="ground_grid" texrepeat="0.5 0.5" texuniform="true"/>
  </asset>

  <worldbody>
    <geom name="ground" size="13 9 0.5" pos="10 5 0" type="plane" contype="0" priority="1" friction="0.6" solref="0.03" rgba="1 1 1 1" material="ground_grid"/>
    <light name="sun" pos="0 0 6" dir="0.188144 0.282216 -0.940721" type="directional"/>
    <body name="chassis" pos="0 0 0.15">
      <inertial pos="-0.1125 0 0.04" mass="4" diaginertia="0.0487801 0.226294 0.261975"/>
      <joint name="root" type="free"/>
      <geom name="chassis_box" class="collision" size="0.28 0.13 0.05" pos="0 0 0.05" type="box" rgba="0.3 0.35 0.4 1"/>
      <site name="imu" size="0.01" pos="-0.1125 0 0.04"/>
      <site name="fl_damper_top" size="0.008" pos="0.35 0.15 0.183333"/>
      <site name="fr_damper_top" size="0.008" pos="0.35 -0.15 0.183333"/>
      <site name="rl_damper_top" size="0.008" pos="-0.25 0.15 0.183333"/>
      <site name="rr_damper_top" size="0.008" pos="-0.25 -0.15 0.183333"/>
      <camera name="track" quat="0.798065 0.465453 -0.192797 -0.330569" pos="-2.5 -2.5 2" mode="trackcom"/>
      <body name="payload" pos="0 0 0.1">
        <inertial pos="0 0 0" mass="0" diaginertia="1e-06 1e-06 1e-06"/>
      </body>
      <body name="fl_arm" pos="0.45 0.15 -0.05">
        <inertial pos="-0.0775862 0 0.0258621" mass="1.45" diaginertia="0.006 0.0073125 0.0028125"/>
        <joint name="fl_hinge" axis="0 1 0"/>
        <geom name="fl_arm_plate" class="visual" size="0.02 0.0790569" pos="-0.075 0 0.025" quat="0.58471 0 0.811242 0" type="capsule" rgba="0.8 0.5 0.1 1"/>
        <site name="fl_damper_bottom" size="0.008" pos="-0.1 0 0.0333333"/>
        <body name="fl_pulley">
          <inertial pos="0 0 0" mass="0.05" diaginertia="1e-06 1e-06 1e-06"/>
          <joint name="fl_gearbox" armature="0.01664" axis="0 1 0"/>
          <geom name="fl_pulley_disc" class="visual" size="0.03 0.012" quat="0.707107 0.707107 0 0" type="cylinder" rgba="0.2 0.2 0.2 1"/>
        </body>
        <body name="fl_wheel" pos="-0.15 0.05 0.05">
          <inertial pos="0 0 0" mass="2" diaginertia="0.01185 0.0225 0.01185"/>
          <joint name="fl_wheel" armature="0.078" damping="0.09" frictionloss="0.085" axis="0 1 0"/>
          <geom name="fl_tyre" class="collision" size="0.15" rgba="0.1 0.1 0.1 1"/>
          <geom name="fl_tread" class="visual" size="0.15 0.03" quat="0.707107 0.707107 0 0" type="cylinder" rgba="0.1 0.1 0.1 1"/>
          <geom name="fl_spoke" class="visual" size="0.12 0.032 0.015" type="box" rgba="0.9 0.9 0.9 1"/>
          <site name="fl_load" size="0.18" rgba="0 0 0 0"/>
        </body>
      </body>
      <body name="fr_arm" pos="0.45 -0.15 -0.05">
        <inertial pos="-0.0775862 0 0.0258621" mass="1.45" diaginertia="0.006 0.0073125 0.0028125"/>
        <joint name="fr_hinge" axis="0 1 0"/>
        <geom name="fr_arm_plate" class="visual" size="0.02 0.0790569" pos="-0.075 0 0.025" quat="0.58471 0 0.811242 0" type="capsule" rgba="0.8 0.5 0.1 1"/>
        <site name="fr_damper_bottom" size="0.008" pos="-0.1 0 0.0333333"/>
        <body name="fr_pulley">
          <inertial pos="0 0 0" mass="0.05" diaginertia="1e-06 1e-06 1e-06"/>
          <joint name="fr_gearbox" armature="0.01664" axis="0 1 0"/>
          <geom name="fr_pulley_disc" class="visual" size="0.03 0.012" quat="0.707107 0.707107 0 0" type="cylinder" rgba="0.2 0.2 0.2 1"/>
        </body>
        <body name="fr_wheel" pos="-0.15 -0.05 0.05">
          <inertial pos="0 0 0" mass="2" diaginertia="0.01185 0.0225 0.01185"/>
          <joint name="fr_wheel" armature="0.078" damping="0.09" frictionloss="0.085" axis="0 1 0"/>
          <geom name="fr_tyre" class="collision" size="0.15" rgba="0.1 0.1 0.1 1"/>
          <geom name="fr_tread" class="visual" size="0.15 0.03" quat="0.707107 0.707107 0 0" type="cylinder" rgba="0.1 0.1 0.1 1"/>
          <geom name="fr_spoke" class="visual" size="0.12 0.032 0.015" type="box" rgba="0.9 0.9 0.9 1"/>
          <site name="fr_load" size="0.18" rgba="0 0 0 0"/>
        </body>
      </body>
      <body name="rl_arm" pos="-0.15 0.15 -0.05">
        <inertial pos="-0.0775862 0 0.0258621" mass="1.45" diaginertia="0.006 0.0073125 0.0028125"/>
        <joint name="rl_hinge" axis="0 1 0"/>
        <geom name="rl_arm_plate" class="visual" size="0.02 0.0790569" pos="-0.075 0 0.025" quat="0.58471 0 0.811242 0" type="capsule" rgba="0.8 0.5 0.1 1"/>
        <site name="rl_damper_bottom" size="0.008" pos="-0.1 0 0.0333333"/>
        <body name="rl_pulley">
          <inertial pos="0 0 0" mass="0.05" diaginertia="1e-06 1e-06 1e-06"/>
          <joint name="rl_gearbox" armature="0.01664" axis="0 1 0"/>
          <geom name="rl_pulley_disc" class="visual" size="0.03 0.012" quat="0.707107 0.707107 0 0" type="cylinder" rgba="0.2 0.2 0.2 1"/>
        </body>
        <body name="rl_wheel" pos="-0.15 0.05 0.05">
          <inertial pos="0 0 0" mass="2" diaginertia="0.01185 0.0225 0.01185"/>
          <joint name="rl_wheel" armature="0.078" damping="0.09" frictionloss="0.085" axis="0 1 0"/>
          <geom name="rl_tyre" class="collision" size="0.15" rgba="0.1 0.1 0.1 1"/>
          <geom name="rl_tread" class="visual" size="0.15 0.03" quat="0.707107 0.707107 0 0" type="cylinder" rgba="0.1 0.1 0.1 1"/>
          <geom name="rl_spoke" class="visual" size="0.12 0.032 0.015" type="box" rgba="0.9 0.9 0.9 1"/>
          <site name="rl_load" size="0.18" rgba="0 0 0 0"/>
        </body>
      </body>
      <body name="rr_arm" pos="-0.15 -0.15 -0.05">
        <inertial pos="-0.0775862 0 0.0258621" mass="1.45" diaginertia="0.006 0.0073125 0.0028125"/>
        <joint name="rr_hinge" axis="0 1 0"/>
        <geom name="rr_arm_plate" class="visual" size="0.02 0.0790569" pos="-0.075 0 0.025" quat="0.58471 0 0.811242 0" type="capsule" rgba="0.8 0.5 0.1 1"/>
        <site name="rr_damper_bottom" size="0.008" pos="-0.1 0 0.0333333"/>
        <body name="rr_pulley">
          <inertial pos="0 0 0" mass="0.05" diaginertia="1e-06 1e-06 1e-06"/>
          <joint name="rr_gearbox" armature="0.01664" axis="0 1 0"/>
          <geom name="rr_pulley_disc" class="visual" size="0.03 0.012" quat="0.707107 0.707107 0 0" type="cylinder" rgba="0.2 0.2 0.2 1"/>
        </body>
        <body name="rr_wheel" pos="-0.15 -0.05 0.05">
          <inertial pos="0 0 0" mass="2" diaginertia="0.01185 0.0225 0.01185"/>
          <joint name="rr_wheel" armature="0.078" damping="0.09" frictionloss="0.085" axis="0 1 0"/>
          <geom name="rr_tyre" class="collision" size="0.15" rgba="0.1 0.1 0.1 1"/>
          <geom name="rr_tread" class="visual" size="0.15 0.03" quat="0.707107 0.707107 0 0" type="cylinder" rgba="0.1 0.1 0.1 1"/>
          <geom name="rr_spoke" class="visual" size="0.12 0.032 0.015" type="box" rgba="0.9 0.9 0.9 1"/>
          <site name="rr_load" size="0.18" rgba="0 0 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <fixed name="fl_belt" stiffness="2000000" damping="660.306" springlength="0">
      <joint joint="fl_gearbox" coef="0.03"/>
      <joint joint="fl_wheel" coef="-0.06"/>
    </fixed>
    <spatial name="fl_damper" limited="true" range="0.173333 0.226667" width="0.012" stiffness="2575.13" damping="161.113" rgba="0.2 0.6 0.9 1" springlength="0.21">
      <site site="fl_damper_top"/>
      <site site="fl_damper_bottom"/>
    </spatial>
    <fixed name="fr_belt" stiffness="2000000" damping="660.306" springlength="0">
      <joint joint="fr_gearbox" coef="0.03"/>
      <joint joint="fr_wheel" coef="-0.06"/>
    </fixed>
    <spatial name="fr_damper" limited="true" range="0.173333 0.226667" width="0.012" stiffness="2575.13" damping="161.113" rgba="0.2 0.6 0.9 1" springlength="0.21">
      <site site="fr_damper_top"/>
      <site site="fr_damper_bottom"/>
    </spatial>
    <fixed name="rl_belt" stiffness="2000000" damping="660.306" springlength="0">
      <joint joint="rl_gearbox" coef="0.03"/>
      <joint joint="rl_wheel" coef="-0.06"/>
    </fixed>
    <spatial name="rl_damper" limited="true" range="0.173333 0.226667" width="0.012" stiffness="2575.13" damping="161.113" rgba="0.2 0.6 0.9 1" springlength="0.21">
      <site site="rl_damper_top"/>
      <site site="rl_damper_bottom"/>
    </spatial>
    <fixed name="rr_belt" stiffness="2000000" damping="660.306" springlength="0">
      <joint joint="rr_gearbox" coef="0.03"/>
      <joint joint="rr_wheel" coef="-0.06"/>
    </fixed>
    <spatial name="rr_damper" limited="true" range="0.173333 0.226667" width="0.012" stiffness="2575.13" damping="161.113" rgba="0.2 0.6 0.9 1" springlength="0.21">
      <site site="rr_damper_top"/>
      <site site="rr_damper_bottom"/>
    </spatial>
  </tendon>

  <actuator>
    <general name="fl_motor" joint="fl_gearbox" ctrlrange="-0.25 0.25" ctrllimited="true" gear="20"/>
    <general name="fr_motor" joint="fr_gearbox" ctrlrange="-0.25 0.25" ctrllimited="true" gear="20"/>
    <general name="rl_motor" joint="rl_gearbox" ctrlrange="-0.25 0.25" ctrllimited="true" gear="20"/>
    <general name="rr_motor" joint="rr_gearbox" ctrlrange="-0.25 0.25" ctrllimited="true" gear="20"/>
  </actuator>

  <sensor>
    <gyro site="imu" name="imu_gyro"/>
    <accelerometer site="imu" name="imu_accel"/>
    <framequat objtype="site" objname="imu" name="imu_quat"/>
    <jointpos joint="fl_wheel" name="fl_wheel_pos"/>
    <jointvel joint="fl_wheel" name="fl_wheel_vel"/>

    <actuatorpos actuator="fl_motor" name="fl_motor_pos"/>

    <actuatorvel actuator="fl_motor" name="fl_motor_vel"/>

    <tendonpos tendon="fl_damper" name="fl_damper_length"/>
    <jointpos joint="fl_hinge" name="fl_hinge_pos"/>
    <jointpos joint="fr_wheel" name="fr_wheel_pos"/>
    <jointvel joint="fr_wheel" name="fr_wheel_vel"/>

    <actuatorpos actuator="fr_motor" name="fr_motor_pos"/>

    <actuatorvel actuator="fr_motor" name="fr_motor_vel"/>

    <tendonpos tendon="fr_damper" name="fr_damper_length"/>
    <jointpos joint="fr_hinge" name="fr_hinge_pos"/>
    <jointpos joint="rl_wheel" name="rl_wheel_pos"/>
    <jointvel joint="rl_wheel" name="rl_wheel_vel"/>

    <actuatorpos actuator="rl_motor" name="rl_motor_pos"/>

    <actuatorvel actuator="rl_motor" name="rl_motor_vel"/>

    <tendonpos tendon="rl_damper" name="rl_damper_length"/>
    <jointpos joint="rl_hinge" name="rl_hinge_pos"/>
    <jointpos joint="rr_wheel" name="rr_wheel_pos"/>
    <jointvel joint="rr_wheel" name="rr_wheel_vel"/>

    <actuatorpos actuator="rr_motor" name="rr_motor_pos"/>

    <actuatorvel actuator="rr_motor" name="rr_motor_vel"/>

    <tendonpos tendon="rr_damper" name="rr_damper_length"/>
    <jointpos joint="rr_hinge" name="rr_hinge_pos"/>
    <touch site="fl_load" name="fl_load"/>
    <touch site="fr_load" name="fr_load"/>
    <touch site="rl_load" name="rl_load"/>
    <touch site="rr_load" name="rr_load"/>
  </sensor>
</mujoco>
