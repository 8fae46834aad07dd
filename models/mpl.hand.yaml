# The MPL hand: fingers -> joints, actuators, touch sensors, and each finger's graft
# neighbour. Every name is checked against mpl_hand.xml when the hand is loaded.
# Finger order here is the order of entries in a Q-network's Layout.
name: mpl
model: mpl_hand.xml
arm:
  z: {joint: arm_z, actuator: A_arm_z}
  x: {joint: arm_x, actuator: A_arm_x}
  y: {joint: arm_y, actuator: A_arm_y}
object: {body: object, geom: object, joint: object}
# Sensors present in the model but not attached to a finger (not observed by default).
other_touch: [S_palm_thumb, S_palm_pinky, S_palm_side, S_palm_back]
# Held at these targets (radians) at the start of every episode unless the task overrides:
# the study pre-bent thumb and index near the object and flexed the wrist.
preshape:
  wrist_FLEX: -0.8
  thumb_ABD: 1.57
  thumb_MCP: 0.0
  thumb_PIP: 0.0
  thumb_DIP: 0.0
  index_MCP: 0.25
  middle_MCP: 0.3
  ring_MCP: 0.9
  pinky_MCP: 0.9
# Action step sizes: joint targets change by `joint_step` rad, the arm by `arm_step` m.
joint_step: 0.05
arm_step: 0.01
# Default object sizes (m) per shape and density (kg/m^3).
object_sizes:
  sphere: [0.026]
  cube: [0.025]
  ellipsoid: [0.03, 0.024, 0.022]
  cuboid: [0.02, 0.03, 0.025]
  cylinder: [0.024, 0.03]
object_density: 300
# The scripted lift `curriculum env check mpl` runs (and the tests): from the E8 start
# (0.17) descend 7 arm steps (fingertips beside the object at arm_z 0.10), close, lift.
check:
  fingers: [thumb, index]
  descend_steps: 7
  close: [A_index_MCP, A_thumb_MCP, A_thumb_PIP]
  close_steps: 30
  task: {object: cube, start_height: 0.17, goal_height: 0.25, steps: 500}
fingers:
  thumb:
    joints: [thumb_ABD, thumb_MCP, thumb_PIP, thumb_DIP]
    actuators: [A_thumb_ABD, A_thumb_MCP, A_thumb_PIP, A_thumb_DIP]
    touch: [S_thumb_proximal, S_thumb_medial, S_thumb_distal]
    distal: S_thumb_distal
  index:
    joints: [index_ABD, index_MCP, index_PIP, index_DIP]
    actuators: [A_index_ABD, A_index_MCP]
    touch: [S_index_proximal, S_index_medial, S_index_distal]
    distal: S_index_distal
  middle:
    joints: [middle_MCP, middle_PIP, middle_DIP]
    actuators: [A_middle_MCP]
    touch: [S_middle_proximal, S_middle_medial, S_middle_distal]
    distal: S_middle_distal
    neighbour:
      finger: index
      map:
        middle_MCP: index_MCP
        middle_PIP: index_PIP
        middle_DIP: index_DIP
        A_middle_MCP: A_index_MCP
        S_middle_proximal: S_index_proximal
        S_middle_medial: S_index_medial
        S_middle_distal: S_index_distal
  ring:
    joints: [ring_ABD, ring_MCP, ring_PIP, ring_DIP]
    actuators: [A_ring_MCP]
    touch: [S_ring_proximal, S_ring_medial, S_ring_distal]
    distal: S_ring_distal
    neighbour:
      finger: middle
      # ring_ABD has no counterpart on the middle finger (it has no ABD): it starts from zeros.
      map:
        ring_MCP: middle_MCP
        ring_PIP: middle_PIP
        ring_DIP: middle_DIP
        A_ring_MCP: A_middle_MCP
        S_ring_proximal: S_middle_proximal
        S_ring_medial: S_middle_medial
        S_ring_distal: S_middle_distal
  pinky:
    joints: [pinky_ABD, pinky_MCP, pinky_PIP, pinky_DIP]
    actuators: [A_pinky_ABD, A_pinky_MCP]
    touch: [S_pinky_proximal, S_pinky_medial, S_pinky_distal]
    distal: S_pinky_distal
    neighbour:
      finger: ring
      # A_pinky_ABD has no actuated counterpart on the ring finger: it starts from zeros.
      map:
        pinky_ABD: ring_ABD
        pinky_MCP: ring_MCP
        pinky_PIP: ring_PIP
        pinky_DIP: ring_DIP
        A_pinky_MCP: A_ring_MCP
        S_pinky_proximal: S_ring_proximal
        S_pinky_medial: S_ring_medial
        S_pinky_distal: S_ring_distal
