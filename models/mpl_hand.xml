<!-- The MPL (Modular Prosthetic Limb) right hand rebuilt from primitives (capsules, boxes).
     Kinematics follow the real MPL (link lengths, finger-base and thumb-base offsets,
     wrist chain; /work/shared/MPL-FACTS.md), with the study's joint names, ranges, 13
     position servos (gain 10), couplings and 19 touch sensors (SEED-FACTS.md), plus x/y/z
     arm slides. models/README.md gives the source of every number.
     Frame: with all joints at 0 the fingers point down (-z), the palm faces +x and the
     index side is +y; finger flexion moves fingertips toward +x; thumb_ABD swings the
     thumb from the index side (+y) round to the front of the palm (+x), thumb flexion
     curls it down and back toward the fingers.
     Heights: table top at z = 0; the object rests on it at the origin, between thumb and
     index. arm_z qpos = h puts the wrist rotation joint at z = h + 0.124 (the flexion
     axis at h + 0.050), so that at h = 0.10 the preshaped fingertips (mpl.hand.yaml) are
     just above the table beside the object (lowest, the middle tip, ~7 mm). -->
<mujoco model="mpl_hand">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="Euler"/>
  <size nconmax="300" njmax="1000"/>

  <default>
    <joint armature="0.01" damping="0.2"/>
    <!-- Hand geoms (contype 2, conaffinity 1) never collide with each other; they touch the
         table and the object (contype 1, conaffinity 3). condim 6: sliding, torsional and
         rolling friction, as in the real MPL model. -->
    <geom contype="2" conaffinity="1" condim="6" friction="1 0.01 0.0005" solref="0.004 1" density="1000" rgba="0.75 0.75 0.78 1"/>
    <site type="box" rgba="1 0.2 0.2 0.25"/>
    <position kp="10"/>
    <!-- Finger servos are torque-limited (0.25 N m): pressing `+` past contact squeezes with
         a bounded force instead of popping a round object out of the pinch (the survey and
         docs/results.md measure it). The wrist and the arm are not limited. -->
    <default class="finger_servo">
      <position forcelimited="true" forcerange="-0.25 0.25"/>
    </default>
    <default class="flex">
      <joint axis="0 -1 0"/>
    </default>
    <default class="thumb">
      <joint axis="0 1 0"/>
    </default>
    <default class="wrist">
      <joint damping="0.4"/>
    </default>
    <!-- Soft, high-friction pads on the palmar side of every phalanx. -->
    <default class="pad">
      <geom friction="2 0.02 0.001" solref="0.01 1" solimp="0.9 0.95 0.004" density="500" rgba="0.35 0.35 0.4 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1"/>
    <geom name="table" contype="1" conaffinity="3" type="box" size="0.5 0.5 0.02" pos="0 0 -0.02" rgba="0.55 0.4 0.3 1"/>

    <body name="arm" pos="0.047 -0.034 0.124">
      <joint name="arm_x" type="slide" axis="1 0 0" range="-0.2 0.2" damping="20"/>
      <joint name="arm_y" type="slide" axis="0 1 0" range="-0.2 0.2" damping="20"/>
      <joint name="arm_z" type="slide" axis="0 0 1" range="0.05 0.5" damping="100"/>
      <geom name="forearm" type="capsule" fromto="0 0 0.02 0 0 0.2" size="0.025" mass="0.2" contype="0" conaffinity="0"/>
      <body name="wrist_rot">
        <joint name="wrist_PRO" class="wrist" axis="0 0 1" range="-1.57 1.57"/>
        <inertial pos="0 0 -0.02" mass="0.05" diaginertia="2e-5 2e-5 2e-5"/>
        <body name="wrist_dev" pos="0 0 -0.0441">
          <joint name="wrist_UDEV" class="wrist" axis="1 0 0" range="-0.261 0.785"/>
          <inertial pos="0 0 -0.015" mass="0.05" diaginertia="2e-5 2e-5 2e-5"/>
          <body name="palm" pos="0 0 -0.030">
            <joint name="wrist_FLEX" class="wrist" axis="0 -1 0" range="-1.04 1.04"/>
            <geom name="palm" type="box" pos="-0.003 0.002 -0.038" size="0.013 0.044 0.034" mass="0.15"/>
            <geom name="thenar" type="capsule" fromto="0.004 0.030 -0.016 0.004 0.016 -0.052" size="0.011" mass="0.02"/>
            <site name="S_palm_thumb" pos="0.013 0.024 -0.036" size="0.006 0.018 0.024"/>
            <site name="S_palm_pinky" pos="0.013 -0.022 -0.04" size="0.006 0.02 0.03"/>
            <site name="S_palm_side" pos="-0.003 0.046 -0.038" size="0.014 0.006 0.034"/>
            <site name="S_palm_back" pos="-0.016 0.002 -0.038" size="0.006 0.044 0.034"/>

            <!-- Thumb: base (thumb0) 20.7 mm below the wrist axis, on the index side. -->
            <body name="thumb0" pos="0.0101 0.0342 -0.0207" xyaxes="0 1 0 -0.8134 0 0.5817">
              <joint name="thumb_ABD" axis="0 0 -1" range="0 2.07"/>
              <geom name="thumb0" type="capsule" fromto="0 0 0 0.0209 0 0" size="0.011"/>
              <body name="thumb_proximal" pos="0.0209 0 0">
                <joint name="thumb_MCP" class="thumb" range="0 1.03"/>
                <geom name="thumb_proximal" type="capsule" fromto="0 0 0 0.0335 0 0" size="0.0105"/>
                <geom name="thumb_proximal_pad" class="pad" type="capsule" fromto="0.004 0 -0.004 0.030 0 -0.004" size="0.0085"/>
                <site name="S_thumb_proximal" pos="0.01675 0 -0.0075" size="0.018 0.011 0.0075"/>
                <body name="thumb_medial" pos="0.0335 0 0">
                  <joint name="thumb_PIP" class="thumb" range="0 1.03"/>
                  <geom name="thumb_medial" type="capsule" fromto="0 0 0 0.0335 0 0" size="0.010"/>
                  <geom name="thumb_medial_pad" class="pad" type="capsule" fromto="0.004 0 -0.004 0.030 0 -0.004" size="0.008"/>
                  <site name="S_thumb_medial" pos="0.01675 0 -0.0075" size="0.018 0.011 0.0075"/>
                  <body name="thumb_distal" pos="0.0335 0 0">
                    <joint name="thumb_DIP" class="thumb" range="-0.819 1.28"/>
                    <geom name="thumb_distal" type="capsule" fromto="0 0 0 0.014 0 0" size="0.009"/>
                    <geom name="thumb_distal_pad" class="pad" type="capsule" fromto="0.003 0 -0.003 0.015 0 -0.003" size="0.008"/>
                    <site name="S_thumb_distal" pos="0.014 0 -0.006" size="0.0125 0.011 0.0075"/>
                  </body>
                </body>
              </body>
            </body>

            <!-- Fingers: base (X0, the ABD joint) 41-45 mm below the palm origin's line,
                 MCP 18 mm further; phalanges 43.5 / 24.5 / 22.5 mm (little 33 / 17.5 / 18). -->
            <body name="index0" pos="-0.001 0.0357 -0.0658">
              <joint name="index_ABD" axis="1 0 0" range="0 0.345"/>
              <geom name="index0" type="capsule" fromto="0 0 0 0 0 -0.018" size="0.0095"/>
              <body name="index_proximal" pos="0 0 -0.018">
                <joint name="index_MCP" class="flex" range="-0.785 1.57"/>
                <geom name="index_proximal" type="capsule" fromto="0 0 0 0 0 -0.0435" size="0.0095"/>
                <geom name="index_proximal_pad" class="pad" type="capsule" fromto="0.004 0 -0.005 0.004 0 -0.039" size="0.008"/>
                <site name="S_index_proximal" pos="0.0075 0 -0.02175" size="0.0075 0.0105 0.02175"/>
                <body name="index_medial" pos="0 0 -0.0435">
                  <joint name="index_PIP" class="flex" range="0 1.72"/>
                  <geom name="index_medial" type="capsule" fromto="0 0 0 0 0 -0.0245" size="0.009"/>
                  <geom name="index_medial_pad" class="pad" type="capsule" fromto="0.004 0 -0.004 0.004 0 -0.021" size="0.0075"/>
                  <site name="S_index_medial" pos="0.0075 0 -0.01225" size="0.0075 0.0100 0.01225"/>
                  <body name="index_distal" pos="0 0 -0.0245">
                    <joint name="index_DIP" class="flex" range="0 1.38"/>
                    <geom name="index_distal" type="capsule" fromto="0 0 0 0 0 -0.014" size="0.0085"/>
                    <geom name="index_distal_pad" class="pad" type="capsule" fromto="0.003 0 -0.003 0.003 0 -0.0155" size="0.0075"/>
                    <site name="S_index_distal" pos="0.0055 0 -0.0125" size="0.0075 0.0100 0.0125"/>
                  </body>
                </body>
              </body>
            </body>
            <body name="middle0" pos="-0.0054 0.013 -0.0779">
              <geom name="middle0" type="capsule" fromto="0 0 0 0 0 -0.018" size="0.0095"/>
              <body name="middle_proximal" pos="0 0 -0.018">
                <joint name="middle_MCP" class="flex" range="-0.785 1.57"/>
                <geom name="middle_proximal" type="capsule" fromto="0 0 0 0 0 -0.0435" size="0.0095"/>
                <geom name="middle_proximal_pad" class="pad" type="capsule" fromto="0.004 0 -0.005 0.004 0 -0.039" size="0.008"/>
                <site name="S_middle_proximal" pos="0.0075 0 -0.02175" size="0.0075 0.0105 0.02175"/>
                <body name="middle_medial" pos="0 0 -0.0435">
                  <joint name="middle_PIP" class="flex" range="0 1.73"/>
                  <geom name="middle_medial" type="capsule" fromto="0 0 0 0 0 -0.0245" size="0.009"/>
                  <geom name="middle_medial_pad" class="pad" type="capsule" fromto="0.004 0 -0.004 0.004 0 -0.021" size="0.0075"/>
                  <site name="S_middle_medial" pos="0.0075 0 -0.01225" size="0.0075 0.0100 0.01225"/>
                  <body name="middle_distal" pos="0 0 -0.0245">
                    <joint name="middle_DIP" class="flex" range="0 1.38"/>
                    <geom name="middle_distal" type="capsule" fromto="0 0 0 0 0 -0.014" size="0.0085"/>
                    <geom name="middle_distal_pad" class="pad" type="capsule" fromto="0.003 0 -0.003 0.003 0 -0.0155" size="0.0075"/>
                    <site name="S_middle_distal" pos="0.0055 0 -0.0125" size="0.0075 0.0100 0.0125"/>
                  </body>
                </body>
              </body>
            </body>
            <body name="ring0" pos="-0.0015 -0.0097 -0.0667">
              <joint name="ring_ABD" axis="-1 0 0" range="0 0.345"/>
              <geom name="ring0" type="capsule" fromto="0 0 0 0 0 -0.018" size="0.009"/>
              <body name="ring_proximal" pos="0 0 -0.018">
                <joint name="ring_MCP" class="flex" range="-0.785 1.57"/>
                <geom name="ring_proximal" type="capsule" fromto="0 0 0 0 0 -0.0435" size="0.009"/>
                <geom name="ring_proximal_pad" class="pad" type="capsule" fromto="0.004 0 -0.005 0.004 0 -0.039" size="0.0075"/>
                <site name="S_ring_proximal" pos="0.0075 0 -0.02175" size="0.0075 0.0100 0.02175"/>
                <body name="ring_medial" pos="0 0 -0.0435">
                  <joint name="ring_PIP" class="flex" range="0 1.72"/>
                  <geom name="ring_medial" type="capsule" fromto="0 0 0 0 0 -0.0245" size="0.0085"/>
                  <geom name="ring_medial_pad" class="pad" type="capsule" fromto="0.004 0 -0.004 0.004 0 -0.021" size="0.007"/>
                  <site name="S_ring_medial" pos="0.0075 0 -0.01225" size="0.0075 0.0095 0.01225"/>
                  <body name="ring_distal" pos="0 0 -0.0245">
                    <joint name="ring_DIP" class="flex" range="0 1.38"/>
                    <geom name="ring_distal" type="capsule" fromto="0 0 0 0 0 -0.014" size="0.008"/>
                    <geom name="ring_distal_pad" class="pad" type="capsule" fromto="0.003 0 -0.003 0.003 0 -0.015" size="0.007"/>
                    <site name="S_ring_distal" pos="0.0055 0 -0.012" size="0.0075 0.0095 0.012"/>
                  </body>
                </body>
              </body>
            </body>
            <body name="pinky0" pos="0.0056 -0.0304 -0.0554">
              <joint name="pinky_ABD" axis="-1 0 0" range="0 0.345"/>
              <geom name="pinky0" type="capsule" fromto="0 0 0 0 0 -0.0179" size="0.0085"/>
              <body name="pinky_proximal" pos="0 0 -0.0179">
                <joint name="pinky_MCP" class="flex" range="-0.785 1.57"/>
                <geom name="pinky_proximal" type="capsule" fromto="0 0 0 0 0 -0.033" size="0.008"/>
                <geom name="pinky_proximal_pad" class="pad" type="capsule" fromto="0.0035 0 -0.004 0.0035 0 -0.029" size="0.0065"/>
                <site name="S_pinky_proximal" pos="0.007 0 -0.0165" size="0.007 0.0090 0.0165"/>
                <body name="pinky_medial" pos="0 0 -0.033">
                  <joint name="pinky_PIP" class="flex" range="0 1.72"/>
                  <geom name="pinky_medial" type="capsule" fromto="0 0 0 0 0 -0.0175" size="0.0075"/>
                  <geom name="pinky_medial_pad" class="pad" type="capsule" fromto="0.0035 0 -0.004 0.0035 0 -0.0145" size="0.006"/>
                  <site name="S_pinky_medial" pos="0.007 0 -0.00875" size="0.007 0.0085 0.00875"/>
                  <body name="pinky_distal" pos="0 0 -0.0175">
                    <joint name="pinky_DIP" class="flex" range="0 1.38"/>
                    <geom name="pinky_distal" type="capsule" fromto="0 0 0 0 0 -0.011" size="0.007"/>
                    <geom name="pinky_distal_pad" class="pad" type="capsule" fromto="0.003 0 -0.003 0.003 0 -0.012" size="0.006"/>
                    <site name="S_pinky_distal" pos="0.005 0 -0.0105" size="0.007 0.0085 0.0105"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <body name="object" pos="0 0 0.025">
      <freejoint name="object"/>
      <geom name="object" contype="1" conaffinity="3" type="box" size="0.025 0.025 0.025" density="300" rgba="0.2 0.5 0.9 1" friction="1 0.02 0.0002"/>
    </body>
  </worldbody>
  <equality>
    <joint joint1="index_PIP" joint2="index_MCP" polycoef="0 1 0 0 0"/>
    <joint joint1="index_DIP" joint2="index_PIP" polycoef="0 1.14 0 0 0"/>
    <joint joint1="middle_PIP" joint2="middle_MCP" polycoef="0 1 0 0 0"/>
    <joint joint1="middle_DIP" joint2="middle_PIP" polycoef="0 1.14 0 0 0"/>
    <joint joint1="ring_PIP" joint2="ring_MCP" polycoef="0 1 0 0 0"/>
    <joint joint1="ring_DIP" joint2="ring_PIP" polycoef="0 1.14 0 0 0"/>
    <joint joint1="pinky_PIP" joint2="pinky_MCP" polycoef="0 1 0 0 0"/>
    <joint joint1="pinky_DIP" joint2="pinky_PIP" polycoef="0 1.14 0 0 0"/>
    <joint joint1="ring_ABD" joint2="pinky_ABD" polycoef="0 0.5 0 0 0"/>
  </equality>

  <actuator>
    <position name="A_arm_x" joint="arm_x" kp="400" ctrlrange="-0.2 0.2"/>
    <position name="A_arm_y" joint="arm_y" kp="400" ctrlrange="-0.2 0.2"/>
    <position name="A_arm_z" joint="arm_z" kp="2000" ctrlrange="0.05 0.5"/>
    <position name="A_wrist_PRO" joint="wrist_PRO" ctrlrange="-1.57 1.57"/>
    <position name="A_wrist_UDEV" joint="wrist_UDEV" ctrlrange="-0.26 0.79"/>
    <position name="A_wrist_FLEX" joint="wrist_FLEX" ctrlrange="-1 1"/>
    <position name="A_thumb_ABD" class="finger_servo" joint="thumb_ABD" ctrlrange="0 2.1"/>
    <position name="A_thumb_MCP" class="finger_servo" joint="thumb_MCP" ctrlrange="0 1"/>
    <position name="A_thumb_PIP" class="finger_servo" joint="thumb_PIP" ctrlrange="0 1"/>
    <position name="A_thumb_DIP" class="finger_servo" joint="thumb_DIP" ctrlrange="-0.82 1.3"/>
    <position name="A_index_ABD" class="finger_servo" joint="index_ABD" ctrlrange="0 0.34"/>
    <position name="A_index_MCP" class="finger_servo" joint="index_MCP" ctrlrange="0 1.6"/>
    <position name="A_middle_MCP" class="finger_servo" joint="middle_MCP" ctrlrange="0 1.6"/>
    <position name="A_ring_MCP" class="finger_servo" joint="ring_MCP" ctrlrange="0 1.6"/>
    <position name="A_pinky_ABD" class="finger_servo" joint="pinky_ABD" ctrlrange="0 0.34"/>
    <position name="A_pinky_MCP" class="finger_servo" joint="pinky_MCP" ctrlrange="0 1.6"/>
  </actuator>

  <sensor>
    <touch name="S_palm_thumb" site="S_palm_thumb"/>
    <touch name="S_palm_pinky" site="S_palm_pinky"/>
    <touch name="S_palm_side" site="S_palm_side"/>
    <touch name="S_palm_back" site="S_palm_back"/>
    <touch name="S_thumb_proximal" site="S_thumb_proximal"/>
    <touch name="S_thumb_medial" site="S_thumb_medial"/>
    <touch name="S_thumb_distal" site="S_thumb_distal"/>
    <touch name="S_index_proximal" site="S_index_proximal"/>
    <touch name="S_index_medial" site="S_index_medial"/>
    <touch name="S_index_distal" site="S_index_distal"/>
    <touch name="S_middle_proximal" site="S_middle_proximal"/>
    <touch name="S_middle_medial" site="S_middle_medial"/>
    <touch name="S_middle_distal" site="S_middle_distal"/>
    <touch name="S_ring_proximal" site="S_ring_proximal"/>
    <touch name="S_ring_medial" site="S_ring_medial"/>
    <touch name="S_ring_distal" site="S_ring_distal"/>
    <touch name="S_pinky_proximal" site="S_pinky_proximal"/>
    <touch name="S_pinky_medial" site="S_pinky_medial"/>
    <touch name="S_pinky_distal" site="S_pinky_distal"/>
  </sensor>
</mujoco>
