# The simulated operator's pour demonstration (docs/operator.md): beside and above the glass,
# the gripper turns about its own z by -90 deg (gripper x up, z forward: the bottle's mouth
# swings toward +y, over the glass; +90 would pour away from it), position held.
version: 1
task: pour
seed_stream: 2
scene: ../scenes/pour.yaml
gripper: right_gripper

start:
  at: {frame: glass, offset: [0.0, -0.13, 0.12]}   # where reach_glass ends
  orientation: {axes: {z: +x, x: +z}}
  holding: bottle

rest: {before: 0.5, after: 1.5}    # the liquid settles before the end
steps:
  - turn: {axis: z, deg: -90, duration: 2.5}

vary:
  positions:
    bottle: [0.05, 0.05]
    right_gripper: [0.05, 0.05, 0.05]   # drawn but unused (bit-for-bit sessions)
    glass: [0.02, 0.02, 0.02]
    start: [0.01, 0.01, 0.01]      # the pour position, after its frame
  durations: 0.15
