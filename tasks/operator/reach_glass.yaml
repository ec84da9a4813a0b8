# The simulated operator's reach_glass demonstration (docs/operator.md): from the grasp (the
# bottle in hand) to beside and above the glass, rising first (z arrives after 60 % of the
# move); orientation kept (METHOD §9's Rx(90 deg) R_EE_left for the glass of LEFT_START).
version: 1
task: reach_glass
seed_stream: 1
scene: ../scenes/pour.yaml
gripper: right_gripper

start:
  at: {frame: bottle}
  orientation: {axes: {z: +x, x: +z}}
  holding: bottle                  # the set-up grasps it first

rest: {before: 0.5, after: 0.5}
steps:
  - move: {to: {frame: glass, offset: [0.0, -0.13, 0.12]}, duration: 3.5, arrive: {z: 0.6}}

vary:
  positions:
    bottle: [0.05, 0.05]
    # drawn but unused (the motion starts at the grasp): kept so that the shipped
    # sessions, drawn in this order, regenerate bit for bit
    right_gripper: [0.05, 0.05, 0.05]
    glass: [0.02, 0.02, 0.02]      # moves the left gripper holding it
  durations: 0.15
