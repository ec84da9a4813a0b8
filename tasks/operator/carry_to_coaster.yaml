# The simulated operator's carry_to_coaster demonstration (docs/operator.md, docs/tasks.md):
# the bottle in hand (grasped at its centre), up 10 cm, over to 8 cm above its place on
# the coaster, then straight down until the bottle's base is 2 mm above the coaster's top
# (bottle half height 0.11 + coaster half height 0.0025 + 0.002). Gripper z forward (+x),
# x up throughout: the bottle stays upright. No grip step: the task file opens the
# gripper when the state ends (tasks/place.yaml).
version: 1
task: carry_to_coaster
seed_stream: 10                    # SeedSequence([set seed, 10, index])
scene: ../scenes/place.yaml
gripper: right_gripper

start:
  at: {frame: bottle}
  orientation: {axes: {z: +x, x: +z}}
  holding: bottle                  # the set-up grasps it first

rest: {before: 0.5, after: 0.5}
steps:
  - move: {to: {frame: start, offset: [0.0, 0.0, 0.10]}, duration: 1.4}
  - move: {to: {frame: coaster, offset: [0.0, 0.0, 0.1945]}, duration: 2.2}
  - move: {to: {frame: coaster, offset: [0.0, 0.0, 0.1145]}, duration: 1.6}

vary:                              # per demonstration, drawn in this order
  positions:
    bottle: [0.05, 0.05]           # +- m along x, y: the scene's range
    coaster: [0.10, 0.10]          # the scene's range: the skill covers every draw
  durations: 0.15
