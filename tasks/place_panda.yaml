# The place job on the Franka Panda (issue 14, docs/panda.md): grasp the bottle from
# above, carry it to the coaster, set it down upright, let go, retreat. The coaster's
# position is drawn (+- 10 cm) with --seed. Every skill is learned (on first use, then
# cached in ../models) from demonstrations taught on the Panda: the simulated operator's
# right hand steers its arm by Cartesian teleoperation (tasks/operator/panda_*.yaml):
#
#   run-task teach tasks/place_panda.yaml --skill panda_grasp_bottle --n 14
#   run-task teach tasks/place_panda.yaml --skill panda_carry_to_coaster --n 14
#   run-task teach tasks/place_panda.yaml --skill panda_retreat --n 14
#   run-task learn tasks/place_panda.yaml
#   run-task tasks/place_panda.yaml --seed 7   # bottle +-5 cm, coaster +-10 cm (scenes/place_panda.yaml)
version: 1
name: place_panda
description: on the Panda, grasp the bottle from above, set it down upright on the coaster, let go, retreat

robot:
  type: sim_panda
  rate_hz: 100
  check_collisions: true
  workspace: {min: [0.10, -0.70, 0.0], max: [0.85, 0.70, 0.90]}

scene: scenes/place_panda.yaml        # table, bottle on it, coaster drawn +-10 cm

models_dir: ../models
skills:
  panda_grasp_bottle:
    type: gmr_dmp
    demos: [demos/panda_grasp_bottle/*.mcap]
    params: {n_components: 6, schedule: parabolic, kp: 100.0, kd: 20.0, random_state: 0}
  panda_carry_to_coaster:
    type: gmr_dmp
    demos: [demos/panda_carry_to_coaster/*.mcap]
    params: {n_components: 8, schedule: parabolic, kp: 100.0, kd: 20.0, random_state: 0}
  panda_retreat:
    type: gmr_dmp
    demos: [demos/panda_retreat/*.mcap]
    params: {n_components: 6, schedule: parabolic, kp: 100.0, kd: 20.0, random_state: 0}

initial: grasp_bottle
states:
  grasp_bottle:
    description: a top grasp, 7 cm above the bottle's centre, hand pointing down as at home
    skill: panda_grasp_bottle
    arm: arm
    goal:
      from: bottle
      offset: [0.0, 0.0, 0.07]
      orientation_from: entry         # the Panda's start orientation: z down, x forward
    tolerances: {position_m: 0.01, orientation_deg: 3, speed_m_s: 0.03}
    timeout: 15
    on_enter: [{gripper: open}]
    on_exit: [{gripper: close}]
    checks: [{check: holding, object: bottle}]
    retries: 1
    on: {succeeded: carry_to_coaster, check_failed: retry, retries_exhausted: failed}

  carry_to_coaster:
    description: up, over and down; the bottle's base 3 mm above the coaster's top, upright
    skill: panda_carry_to_coaster
    arm: arm
    goal:
      from: coaster
      # coaster half height 0.0025 + bottle half height 0.10 + the grasp 0.07 above the
      # bottle's centre + 3 mm: the bottle settles onto the coaster when it is let go
      offset: [0.0, 0.0, 0.1755]
      orientation_from: entry
    tolerances: {position_m: 0.005, orientation_deg: 3, speed_m_s: 0.02}
    timeout: 20
    monitors: {holding: {object: bottle}}
    checks: [{check: holding, object: bottle}]
    on: {succeeded: retreat}

  retreat:
    description: let go (the bottle settles onto the coaster), the open hand up 12 cm, back 5 cm
    skill: panda_retreat
    arm: arm
    goal:
      from: entry
      offset: [-0.05, 0.0, 0.12]      # up, and back toward the robot
      orientation_from: entry
    tolerances: {position_m: 0.01, orientation_deg: 3, speed_m_s: 0.03}
    timeout: 15
    on_enter: [{gripper: open}]       # the release
    checks:
      - {check: placed, object: bottle, on: coaster, tolerance_m: 0.02}
      - {check: upright, object: bottle, max_deg: 10}
      - {check: released, object: bottle}
    on: {succeeded: done}

final:
  done: success
  failed: failure

logging:
  dir: ../logs
  telemetry_hz: 100
  world_hz: 20
  links_hz: 10
  flush_s: 1.0
