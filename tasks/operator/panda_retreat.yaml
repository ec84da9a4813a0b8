# The simulated operator's retreat on the Panda (tasks/place_panda.yaml, docs/panda.md):
# the bottle stands on the coaster in the hand (the set-up grasps it from above and
# brings it there, its base 2 mm above the coaster's top); the operator opens the
# gripper (the bottle settles onto the coaster), waits, and takes the hand up 12 cm and
# back 5 cm toward the robot, rising first (z arrives after half the move) so that the
# fingers leave the bottle upward.
version: 1
task: panda_retreat
seed_stream: 32
scene: ../scenes/place_panda.yaml
robot: sim_panda
gripper: arm_gripper

start:
  at: {frame: coaster, offset: [0.0, 0.0, 0.1745]}
  orientation: {axes: {z: -z, x: +x}}
  holding: bottle
  grasp_offset: [0.0, 0.0, 0.07]

rest: {before: 0.5, after: 0.5}
steps:
  - grip: open
  - hold: 0.4
  - move: {to: {frame: start, offset: [-0.05, 0.0, 0.12]}, duration: 2.0, arrive: {z: 0.5}}

vary:
  positions:
    bottle: [0.05, 0.05]
    coaster: [0.10, 0.10]
  durations: 0.15
