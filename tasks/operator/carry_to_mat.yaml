# The simulated operator's carry_to_mat demonstration (docs/handover.md): the right gripper
# holds the bottle out at the handover pose (`other`), the left gripper is at its grasp
# (take_bottle's end). The operator closes the left gripper (both hold the bottle), opens
# the right one (the left carries it now), moves the bottle 6 cm toward the left arm's
# side and 4 cm up, over to 8 cm above its place on the mat, and straight down until the
# bottle's base is 2 mm above the mat's top (bottle half height 0.11 + mat half height
# 0.0025 + 0.002 - the grasp 0.03 below the centre). Orientation kept: the bottle stays
# upright. No release: the task file opens the gripper when the state ends.
version: 1
task: carry_to_mat
seed_stream: 22
scene: ../scenes/handover.yaml
gripper: left_gripper

start:
  at: {frame: bottle, offset: [0.0, 0.0, -0.03]}
  orientation: {quaternion: [0.65328148, -0.27059805, 0.65328148, 0.27059805]}

other:
  gripper: right_gripper
  at: {frame: table, offset: [0.0, -0.10, 0.305]}
  orientation: {axes: {z: +x, x: +z}}
  holding: bottle
  grasp_offset: [0.0, 0.0, 0.03]

rest: {before: 0.5, after: 0.5}
steps:
  - grip: close                    # the left gripper takes hold: both hold the bottle
  - hold: 0.3
  - grip: {action: open, gripper: right_gripper}   # the right one lets go
  - hold: 0.2
  - move: {to: {frame: start, offset: [0.0, 0.06, 0.04]}, duration: 1.2}
  - move: {to: {frame: mat, offset: [0.0, 0.0, 0.1645]}, duration: 2.2}
  - move: {to: {frame: mat, offset: [0.0, 0.0, 0.0845]}, duration: 1.6}

vary:
  positions:
    table: [0.015, 0.015]           # the handover pose +- 1.5 cm
    mat: [0.05, 0.05]              # the scene's range: the skill covers every draw
  durations: 0.15
