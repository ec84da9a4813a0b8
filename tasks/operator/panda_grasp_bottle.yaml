# The simulated operator's grasp on the Panda (tasks/place_panda.yaml, docs/panda.md): a
# top grasp. From the Panda's start (its home, hand pointing down) to a pre-grasp point
# 12 cm above the grasp, then a pure descent to the grasp, 7 cm above the bottle's centre
# (3 cm below its top: the fingers hold its upper part, the palm clear of it). Gripper z
# down (-z), x forward (+x) throughout, as at home. The teaching pipeline closes the
# gripper after the last frame (hal/teleop/simulated.py): the motion has no grip step.
version: 1
task: panda_grasp_bottle
seed_stream: 30                    # SeedSequence([set seed, 30, index])
scene: ../scenes/place_panda.yaml
robot: sim_panda                   # taught on the Panda: the right hand steers its arm
gripper: arm_gripper

start:
  at: {frame: arm_gripper}         # where the robot's gripper starts, moved by vary
  orientation: {axes: {z: -z, x: +x}}

rest: {before: 0.5, after: 0.5}
steps:
  - move: {to: {frame: bottle, offset: [0.0, 0.0, 0.19]}, duration: 2.2}
  - hold: 0.15
  - move: {to: {frame: bottle, offset: [0.0, 0.0, 0.07]}, duration: 1.6}

vary:                              # per demonstration, drawn in this order
  positions:
    bottle: [0.05, 0.05]           # +- m along x, y: the scene's range
    arm_gripper: [0.05, 0.05, 0.05]
  durations: 0.15
