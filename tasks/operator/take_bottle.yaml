# The simulated operator's take_bottle demonstration (docs/handover.md): the right gripper
# holds the bottle out at the handover pose (the set-up: `other`); the left gripper, from
# its start (z forward, x along +y), turns to x up, z 45 deg to the right (toward -y) and
# comes to 10 cm behind its grasp along that axis, then straight in to the grasp, 3 cm
# below the bottle's centre (6 cm under the right gripper). The teaching pipeline closes
# the gripper after the last frame (no grip step), as for grasp_bottle.
version: 1
task: take_bottle
seed_stream: 21
scene: ../scenes/handover.yaml
gripper: left_gripper

start:
  at: {frame: left_gripper}        # where the robot's left gripper starts, moved by vary
  orientation: {axes: {z: +x, x: +y}}

other:                             # the right gripper holds the bottle out to it
  gripper: right_gripper
  at: {frame: table, offset: [0.0, -0.10, 0.305]}
  orientation: {axes: {z: +x, x: +z}}
  holding: bottle
  grasp_offset: [0.0, 0.0, 0.03]

rest: {before: 0.5, after: 0.5}
steps:
  - move:
      to: {frame: bottle, offset: [-0.0707, 0.0707, -0.03]}
      orientation: {quaternion: [0.65328148, -0.27059805, 0.65328148, 0.27059805]}
      duration: 2.6
  - hold: 0.15
  - move: {to: {frame: bottle, offset: [0.0, 0.0, -0.03]}, duration: 1.4}

vary:
  positions:
    table: [0.015, 0.015]           # the handover pose +- 1.5 cm (bring_to_handover's)
    left_gripper: [0.02, 0.02, 0.02]
  durations: 0.15
