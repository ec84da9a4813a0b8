# The simulated operator's carry on the Panda (tasks/place_panda.yaml, docs/panda.md): the
# bottle in hand (the top grasp, 7 cm above its centre), up 10 cm, over to 8 cm above
# its place on the coaster, then straight down until the bottle's base is 2 mm above the
# coaster's top (coaster half height 0.0025 + bottle half height 0.10 + the grasp 0.07 +
# 0.002). Gripper z down, x forward throughout: the bottle stays upright. No grip step:
# the task file opens the gripper when the next state starts.
version: 1
task: panda_carry_to_coaster
seed_stream: 31
scene: ../scenes/place_panda.yaml
robot: sim_panda
gripper: arm_gripper

start:
  at: {frame: bottle, offset: [0.0, 0.0, 0.07]}
  orientation: {axes: {z: -z, x: +x}}
  holding: bottle                  # the set-up grasps it first, from above
  grasp_offset: [0.0, 0.0, 0.07]

rest: {before: 0.5, after: 0.5}
steps:
  - move: {to: {frame: start, offset: [0.0, 0.0, 0.10]}, duration: 1.4}
  - move: {to: {frame: coaster, offset: [0.0, 0.0, 0.2545]}, duration: 2.2}
  - move: {to: {frame: coaster, offset: [0.0, 0.0, 0.1745]}, duration: 1.6}

vary:                              # per demonstration, drawn in this order
  positions:
    bottle: [0.05, 0.05]           # the scene's ranges: the skill covers every draw
    coaster: [0.10, 0.10]
  durations: 0.15
