# The Panda's first job: a state moving its one arm (named "arm" by the robot) from home
# to 15 cm above the bottle, hand pointing down as at home. No skill is learned: without
# one the arm servos to the goal. (The place job on the Panda, with skills taught on it,
# comes later.)
#
#   run-task tasks/panda_reach.yaml                # nominal world
#   run-task tasks/panda_reach.yaml --seed 3       # bottle +-5 cm (scenes/panda_table.yaml)
version: 1
name: panda_reach
description: move the Panda's hand above the bottle

robot:
  type: sim_panda
  rate_hz: 100
  check_collisions: true
  workspace: {min: [0.10, -0.70, 0.0], max: [0.85, 0.70, 0.90]}

scene: scenes/panda_table.yaml        # a table, a bottle on it

models_dir: ../models
initial: above_bottle
states:
  above_bottle:
    description: the fingertip centre 15 cm above the bottle's top, pointing down
    arm: arm
    goal:
      from: bottle
      offset: [0.0, 0.0, 0.25]        # the bottle's centre is 0.10 m above the table
      orientation_from: entry
      follow: false
    tolerances: {position_m: 0.01, orientation_deg: 3, speed_m_s: 0.03}
    timeout: 10
    on_enter: [{gripper: open}]
    on: {succeeded: done}

final:
  done: success
  failed: failure

logging:
  dir: ../logs
  telemetry_hz: 100
  world_hz: 20
  links_hz: 10
