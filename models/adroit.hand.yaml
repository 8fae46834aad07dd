# ADROIT (the 24-DoF Shadow-based hand of the DAPG benchmark), over its relocate scene as
# published in gymnasium-robotics 1.4.2, unmodified. The MJCF is not in the repository:
# `scripts/fetch-models` puts it in models/third_party/adroit/ (with its LICENSE.md).
# Every name is checked against adroit_relocate.xml when the hand is loaded.
name: adroit
model: third_party/adroit/adroit_relocate.xml
fetch: scripts/fetch-models adroit
# The forearm body sits at (0, -0.7, 0.2) with euler (-1.57, 0, 3.14): its local axes are
# not the world's. ARTy (local y) moves the hand up, ARTx (local x) along world -x and
# ARTz (local z, the forearm's axis) along world +y, toward the object.
arm:
  z: {joint: ARTy, actuator: A_ARTy}
  x: {joint: ARTx, actuator: A_ARTx, sign: -1}
  y: {joint: ARTz, actuator: A_ARTz}
# The ball is on six separate joints (OBJTx/y/z slides, OBJRx/y/z hinges), not a free
# joint: the env places it with the slides.
object: {body: Object, geom: sphere}
table: {body: table}
# ADROIT's arm servos are springs (force 500 ctrl - 200 q) carrying a 4.9 kg arm: each
# start control is the one that holds its joint where the episode starts.
start_control: hold
# Targets stay within each joint's range: at the bottom of ARTy's range more `-` would
# wind the arm's target down out of sight of the observation (it sees only ARTy).
target_range: joint
# The arm follows a step of its target about 15 agent steps late: the network also sees
# the arm's target (input `arm:z_target`), not only where the arm is.
observe_arm_target: true
other_touch: [ST_Tch_ffmetacarpal, ST_Tch_mfmetacarpal, ST_Tch_rfmetacarpal, ST_Tch_lfmetacarpal, ST_Tch_thmetacarpal, ST_Tch_palm]
# Held at these targets at the start of every episode unless the task overrides: the
# forearm tilted down (ARRx) and moved over the ball (ARTz forward, ARTx sideways) so that
# the ball sits between the index and middle fingertips (pre-bent at the MCP) in front
# and the thumb tip, swept under the palm, behind it.
preshape:
  ARRx: 0.25
  ARTz: 0.173
  ARTx: -0.033
  THJ4: 0.0
  THJ3: 1.2
  THJ1: -0.5
  FFJ2: 0.6
  MFJ2: 0.6
joint_step: 0.05
arm_step: 0.02
object_sizes:
  sphere: [0.035]
  cube: [0.03]
  ellipsoid: [0.04, 0.032, 0.03]
  cuboid: [0.025, 0.035, 0.03]
  cylinder: [0.03, 0.035]
object_density: 1000
synergies:
  thumb_close: {A_THJ4: 1.0, A_THJ3: -0.8}
  index_close: {A_FFJ2: 1.0, A_FFJ1: 1.0, A_FFJ0: 1.0}
  middle_close: {A_MFJ2: 1.0, A_MFJ1: 1.0, A_MFJ0: 1.0}
  ring_close: {A_RFJ2: 1.0, A_RFJ1: 1.0, A_RFJ0: 1.0}
  little_close: {A_LFJ2: 1.0, A_LFJ1: 1.0, A_LFJ0: 1.0}
# The scripted lifts `curriculum env check adroit` runs (and the tests): from the start
# height 0.1 descend 5 arm steps (the arm rests on the bottom of its range, ARTy 0, with
# the fingertips beside the ball), close, lift.
check:
  fingers: [thumb, index]
  descend_steps: 5
  close: [index_close, thumb_close]
  close_steps: 30
  task: {object: sphere, start_height: 0.1, goal_height: 0.15, steps: 300}
  also:
    - fingers: [thumb, index, middle]
      close: [index_close, middle_close, thumb_close]
      close_steps: 30
fingers:
  thumb:
    joints: [THJ4, THJ3, THJ2, THJ1, THJ0]
    actuators: [thumb_close]
    touch: [ST_Tch_thproximal, ST_Tch_thmiddle, ST_Tch_thtip]
    distal: ST_Tch_thtip
  index:
    joints: [FFJ3, FFJ2, FFJ1, FFJ0]
    actuators: [A_FFJ3, index_close]
    touch: [ST_Tch_ffproximal, ST_Tch_ffmiddle, ST_Tch_fftip]
    distal: ST_Tch_fftip
  middle:
    joints: [MFJ3, MFJ2, MFJ1, MFJ0]
    actuators: [A_MFJ3, middle_close]
    touch: [ST_Tch_mfproximal, ST_Tch_mfmiddle, ST_Tch_mftip]
    distal: ST_Tch_mftip
    neighbour:
      finger: index
      map:
        MFJ3: FFJ3
        MFJ2: FFJ2
        MFJ1: FFJ1
        MFJ0: FFJ0
        A_MFJ3: A_FFJ3
        middle_close: index_close
        ST_Tch_mfproximal: ST_Tch_ffproximal
        ST_Tch_mfmiddle: ST_Tch_ffmiddle
        ST_Tch_mftip: ST_Tch_fftip
  ring:
    joints: [RFJ3, RFJ2, RFJ1, RFJ0]
    actuators: [A_RFJ3, ring_close]
    touch: [ST_Tch_rfproximal, ST_Tch_rfmiddle, ST_Tch_rftip]
    distal: ST_Tch_rftip
    neighbour:
      finger: middle
      map:
        RFJ3: MFJ3
        RFJ2: MFJ2
        RFJ1: MFJ1
        RFJ0: MFJ0
        A_RFJ3: A_MFJ3
        ring_close: middle_close
        ST_Tch_rfproximal: ST_Tch_mfproximal
        ST_Tch_rfmiddle: ST_Tch_mfmiddle
        ST_Tch_rftip: ST_Tch_mftip
  little:
    joints: [LFJ4, LFJ3, LFJ2, LFJ1, LFJ0]
    actuators: [A_LFJ4, A_LFJ3, little_close]
    touch: [ST_Tch_lfproximal, ST_Tch_lfmiddle, ST_Tch_lftip]
    distal: ST_Tch_lftip
    neighbour:
      finger: ring
      # LFJ4 (the metacarpal) has no counterpart on the ring finger: it starts from zeros.
      map:
        LFJ3: RFJ3
        LFJ2: RFJ2
        LFJ1: RFJ1
        LFJ0: RFJ0
        A_LFJ3: A_RFJ3
        little_close: ring_close
        ST_Tch_lfproximal: ST_Tch_rfproximal
        ST_Tch_lfmiddle: ST_Tch_rfmiddle
        ST_Tch_lftip: ST_Tch_rftip
