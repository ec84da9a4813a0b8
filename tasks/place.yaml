# The place job (issue 14): grasp the bottle with the right arm, carry it to the coaster,
# set it down upright, let go, retreat. The coaster's position is drawn (+- 10 cm) with
# --seed; nothing is in the left gripper. Skills are learned (on first use, then cached in
# ../models) from the teleoperated demonstrations in demos/: grasp_bottle is the pour
# job's (the same grasp), carry_to_coaster and retreat are taught for this job
# (docs/tasks.md):
#
#   run-task teach tasks/place.yaml --skill carry_to_coaster --n 14
#   run-task teach tasks/place.yaml --skill retreat --n 14
#   run-task learn tasks/place.yaml
#   run-task tasks/place.yaml --seed 7       # bottle +-5 cm, coaster +-10 cm (scenes/place.yaml)
version: 1
name: place
description: grasp the bottle, set it down upright on the coaster, let go, retreat

robot:
  type: sim_baxter
  rate_hz: 100
  check_collisions: true
  workspace: {min: [0.25, -0.95, -0.30], max: [1.20, 0.95, 0.80]}

scene: scenes/place.yaml              # table, bottle on it, coaster drawn +-10 cm

models_dir: ../models
skills:
  grasp_bottle:
    type: gmr_dmp
    demos: [demos/grasp_bottle/*.mcap]
    params: {n_components: 6, schedule: parabolic, kp: 100.0, kd: 20.0, random_state: 0}
  carry_to_coaster:
    type: gmr_dmp
    demos: [demos/carry_to_coaster/*.mcap]
    params: {n_components: 8, schedule: parabolic, kp: 100.0, kd: 20.0, random_state: 0}
  retreat:
    type: gmr_dmp
    demos: [demos/retreat/*.mcap]
    params: {n_components: 6, schedule: parabolic, kp: 100.0, kd: 20.0, random_state: 0}

initial: grasp_bottle
states:
  grasp_bottle:
    description: the pour job's grasp, 3 cm above the bottle's centre, gripper z forward, x up
    skill: grasp_bottle
    arm: right
    goal:
      from: bottle
      offset: [0.0, 0.0, 0.03]
      orientation_from: entry         # the right arm's start orientation: z forward, x up
    tolerances: {position_m: 0.01, orientation_deg: 3, speed_m_s: 0.03}
    timeout: 15
    on_enter: [{gripper: open}]
    on_exit: [{gripper: close}]
    checks: [{check: holding, object: bottle}]
    retries: 1
    on: {succeeded: carry_to_coaster, check_failed: retry, retries_exhausted: failed}

  carry_to_coaster:
    description: up, over and down; the bottle's base 3 mm above the coaster's top, upright
    skill: carry_to_coaster
    arm: right
    goal:
      from: coaster
      # bottle half height 0.11 + coaster half height 0.0025 + the grasp 0.03 above the
      # bottle's centre + 3 mm: the bottle settles onto the coaster when it is let go
      offset: [0.0, 0.0, 0.1455]
      orientation_from: entry
    tolerances: {position_m: 0.005, orientation_deg: 3, speed_m_s: 0.02}
    timeout: 20
    monitors: {holding: {object: bottle}}
    checks: [{check: holding, object: bottle}]
    on: {succeeded: retreat}

  retreat:
    description: let go (the bottle settles onto the coaster), the open hand up 12 cm, back 10 cm
    skill: retreat
    arm: right
    goal:
      from: entry
      offset: [0.0, -0.10, 0.12]      # up, and back toward the right arm's side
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
