<!-- The study's 4-finger gripper, written from primitives (capsules, boxes, spheres).
     Arm: x/y/z slides (arm_z qpos = height of the palm centre in metres).
     Wrist: flexion (about y) and abduction (about x) hinges.
     Two claws on hinges (about y), each holding two rigidly coupled fingers (4 fingers).
     Touch: 2 sites per finger (tip, inner lower part) = 8, plus 2 on the claws' upper part.
     Position actuators, one per joint. Table top at z = 0; the object rests on it. -->
<mujoco model="gripper">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="Euler"/>
  <size nconmax="200" njmax="600"/>

  <default>
    <joint armature="0.005" damping="0.5"/>
    <!-- Hand geoms (contype 2, conaffinity 1) never collide with each other; they touch the
         table and the object (contype 1, conaffinity 3). -->
    <geom contype="2" conaffinity="1" friction="1 0.01 0.0001" solref="0.004 1" condim="4" rgba="0.6 0.6 0.65 1"/>
    <site type="box" rgba="1 0.2 0.2 0.3"/>
    <default class="finger">
      <geom type="capsule" size="0.008" mass="0.01"/>
    </default>
    <default class="claw_servo">
      <position kp="6" ctrlrange="-0.5 0.9"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1"/>
    <geom name="table" contype="1" conaffinity="3" type="box" size="0.5 0.5 0.02" pos="0 0 -0.02" rgba="0.55 0.4 0.3 1"/>

    <body name="arm" pos="0 0 0">
      <joint name="arm_x" type="slide" axis="1 0 0" range="-0.2 0.2" damping="20"/>
      <joint name="arm_y" type="slide" axis="0 1 0" range="-0.2 0.2" damping="20"/>
      <joint name="arm_z" type="slide" axis="0 0 1" range="0.05 0.5" damping="20"/>
      <geom name="arm_rod" type="capsule" fromto="0 0 0.04 0 0 0.3" size="0.012" mass="0.05" contype="0" conaffinity="0"/>
      <body name="wrist" pos="0 0 0.03">
        <joint name="wrist_flex" axis="0 1 0" range="-0.5 0.5" damping="2"/>
        <joint name="wrist_abd" axis="1 0 0" range="-0.5 0.5" damping="2"/>
        <geom name="palm" type="box" size="0.06 0.03 0.01" pos="0 0 -0.03" mass="0.05"/>

        <body name="claw_left" pos="-0.052 0 -0.04">
          <joint name="claw_left" axis="0 -1 0" range="-0.5 0.9"/>
          <geom name="claw_left_bar" type="box" size="0.006 0.028 0.008" pos="0 0 -0.004" mass="0.01"/>
          <site name="S_claw_left_upper" pos="0.004 0 -0.004" size="0.006 0.03 0.01"/>
          <geom name="left_a" class="finger" fromto="0 0.015 -0.01 0 0.015 -0.10"/>
          <geom name="left_b" class="finger" fromto="0 -0.015 -0.01 0 -0.015 -0.10"/>
          <site name="S_left_a_tip" type="sphere" pos="0.002 0.015 -0.102" size="0.0115"/>
          <site name="S_left_b_tip" type="sphere" pos="0.002 -0.015 -0.102" size="0.0115"/>
          <site name="S_left_a_inner" pos="0.006 0.015 -0.05" size="0.006 0.0095 0.038"/>
          <site name="S_left_b_inner" pos="0.006 -0.015 -0.05" size="0.006 0.0095 0.038"/>
        </body>

        <body name="claw_right" pos="0.052 0 -0.04">
          <joint name="claw_right" axis="0 1 0" range="-0.5 0.9"/>
          <geom name="claw_right_bar" type="box" size="0.006 0.028 0.008" pos="0 0 -0.004" mass="0.01"/>
          <site name="S_claw_right_upper" pos="-0.004 0 -0.004" size="0.006 0.03 0.01"/>
          <geom name="right_a" class="finger" fromto="0 0.015 -0.01 0 0.015 -0.10"/>
          <geom name="right_b" class="finger" fromto="0 -0.015 -0.01 0 -0.015 -0.10"/>
          <site name="S_right_a_tip" type="sphere" pos="-0.002 0.015 -0.102" size="0.0115"/>
          <site name="S_right_b_tip" type="sphere" pos="-0.002 -0.015 -0.102" size="0.0115"/>
          <site name="S_right_a_inner" pos="-0.006 0.015 -0.05" size="0.006 0.0095 0.038"/>
          <site name="S_right_b_inner" pos="-0.006 -0.015 -0.05" size="0.006 0.0095 0.038"/>
        </body>
      </body>
    </body>

    <body name="object" pos="0 0 0.04">
      <freejoint name="object"/>
      <geom name="object" contype="1" conaffinity="3" type="sphere" size="0.04" density="300" rgba="0.2 0.5 0.9 1" friction="1 0.02 0.0002"/>
    </body>
  </worldbody>

  <actuator>
    <position name="A_arm_x" joint="arm_x" kp="400" ctrlrange="-0.2 0.2"/>
    <position name="A_arm_y" joint="arm_y" kp="400" ctrlrange="-0.2 0.2"/>
    <position name="A_arm_z" joint="arm_z" kp="400" ctrlrange="0.05 0.5"/>
    <position name="A_wrist_flex" joint="wrist_flex" kp="20" ctrlrange="-0.5 0.5"/>
    <position name="A_wrist_abd" joint="wrist_abd" kp="20" ctrlrange="-0.5 0.5"/>
    <position name="A_claw_left" joint="claw_left" class="claw_servo"/>
    <position name="A_claw_right" joint="claw_right" class="claw_servo"/>
  </actuator>

  <sensor>
    <touch name="S_left_a_tip" site="S_left_a_tip"/>
    <touch name="S_left_a_inner" site="S_left_a_inner"/>
    <touch name="S_left_b_tip" site="S_left_b_tip"/>
    <touch name="S_left_b_inner" site="S_left_b_inner"/>
    <touch name="S_right_a_tip" site="S_right_a_tip"/>
    <touch name="S_right_a_inner" site="S_right_a_inner"/>
    <touch name="S_right_b_tip" site="S_right_b_tip"/>
    <touch name="S_right_b_inner" site="S_right_b_inner"/>
    <touch name="S_claw_left_upper" site="S_claw_left_upper"/>
    <touch name="S_claw_right_upper" site="S_claw_right_upper"/>
  </sensor>
</mujoco>
