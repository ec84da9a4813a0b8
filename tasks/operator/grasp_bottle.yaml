# The simulated operator's grasp_bottle demonstration (docs/operator.md): from a start above
# and behind the bottle to a pre-grasp point 14 cm above its centre, then a pure descent to
# the centre; gripper z forward (+x), x up throughout. The teaching pipeline closes the
# gripper after the last frame (hal/teleop/simulated.py), so the motion has no grip step.
version: 1
task: grasp_bottle
seed_stream: 0                     # SeedSequence([set seed, 0, index]): the shipped demos
scene: ../scenes/pour.yaml
gripper: right_gripper

start:
  at: {frame: right_gripper}       # where the robot's gripper starts, moved by vary
  orientation: {axes: {z: +x, x: +z}}

rest: {before: 0.5, after: 0.5}    # standing still, s (not stretched)
steps:
  - move: {to: {frame: bottle, offset: [0.0, 0.0, 0.14]}, duration: 2.2}
  - hold: 0.15
  - move: {to: {frame: bottle}, duration: 1.6}

vary:                              # per demonstration, drawn in this order
  positions:
    bottle: [0.05, 0.05]           # +- m along x, y
    right_gripper: [0.05, 0.05, 0.05]
  durations: 0.15                  # +- 15 %
