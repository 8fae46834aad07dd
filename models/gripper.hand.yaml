# The study's gripper: two claws, each two rigidly coupled fingers with 2 touch sensors.
# Every name is checked against gripper.xml when the hand is loaded.
name: gripper
model: gripper.xml
arm:
  z: {joint: arm_z, actuator: A_arm_z}
  x: {joint: arm_x, actuator: A_arm_x}
  y: {joint: arm_y, actuator: A_arm_y}
object: {body: object, geom: object, joint: object}
other_touch: [S_claw_left_upper, S_claw_right_upper]
preshape:
  claw_left: -0.3
  claw_right: -0.3
joint_step: 0.05
arm_step: 0.01
# Default object sizes (m) per shape and density (kg/m^3).
object_sizes:
  sphere: [0.04]
  cube: [0.035]
  ellipsoid: [0.045, 0.035, 0.035]
  cuboid: [0.03, 0.045, 0.035]
  cylinder: [0.035, 0.04]
object_density: 300
# The scripted lift `curriculum env check gripper` runs (and the tests): close, then lift.
check:
  fingers: [claw_left, claw_right]
  close: [A_claw_left, A_claw_right]
  close_steps: 24
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 250}
fingers:
  claw_left:
    joints: [claw_left]
    actuators: [A_claw_left]
    touch: [S_left_a_tip, S_left_a_inner, S_left_b_tip, S_left_b_inner]
    distal: S_left_a_tip
  claw_right:
    joints: [claw_right]
    actuators: [A_claw_right]
    touch: [S_right_a_tip, S_right_a_inner, S_right_b_tip, S_right_b_inner]
    distal: S_right_a_tip
    neighbour:
      finger: claw_left
      map:
        claw_right: claw_left
        A_claw_right: A_claw_left
        S_right_a_tip: S_left_a_tip
        S_right_a_inner: S_left_a_inner
        S_right_b_tip: S_left_b_tip
        S_right_b_inner: S_left_b_inner
