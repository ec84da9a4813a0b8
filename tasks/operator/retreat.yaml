# The simulated operator's retreat demonstration (docs/tasks.md): the bottle stands on the
# coaster in the gripper (the set-up grasps it and brings it there, its base 2 mm above
# the coaster's top); the operator opens the gripper (the bottle settles onto the
# coaster), waits, and takes the hand up 12 cm and back 10 cm toward the right arm's side
# (-y), rising first (z arrives after half the move) so that the fingers leave the bottle
# upward. (Back toward the robot, -x, folds the forearm into the torso.)
version: 1
task: retreat
seed_stream: 11
scene: ../scenes/place.yaml
gripper: right_gripper

start:
  at: {frame: coaster, offset: [0.0, 0.0, 0.1145]}
  orientation: {axes: {z: +x, x: +z}}
  holding: bottle

rest: {before: 0.5, after: 0.5}
steps:
  - grip: open
  - hold: 0.4
  - move: {to: {frame: start, offset: [0.0, -0.10, 0.12]}, duration: 2.0, arrive: {z: 0.5}}

vary:
  positions:
    bottle: [0.05, 0.05]
    coaster: [0.10, 0.10]
  durations: 0.15
