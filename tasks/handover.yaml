# The handover job (issue 14, bimanual): the right arm grasps the bottle and brings it to a
# handover pose between the arms; the left arm (empty at the start) reaches and takes it;
# the right arm lets go and retreats while the left carries the bottle to the mat (one
# state, a motion per arm: both arms move at once); the left sets it down upright on the
# mat (drawn +- 5 cm with --seed), lets go and retreats. Skills are learned (on first use,
# then cached in ../models) from the teleoperated demonstrations in demos/: grasp_bottle
# is the pour job's; bring_to_handover, take_bottle and carry_to_mat are taught for this
# job (docs/handover.md); the two retreats servo to their goals (no skill).
#
#   run-task teach tasks/handover.yaml --skill bring_to_handover --n 14
#   run-task teach tasks/handover.yaml --skill take_bottle --n 14
#   run-task teach tasks/handover.yaml --skill carry_to_mat --n 14
#   run-task learn tasks/handover.yaml
#   run-task tasks/handover.yaml --seed 7     # bottle +-5 cm, mat +-5 cm (scenes/handover.yaml)
version: 1
name: handover
description: the right arm hands the bottle to the left, which sets it down upright on the mat

robot:
  type: sim_baxter
  rate_hz: 100
  check_collisions: true
  workspace: {min: [0.25, -0.95, -0.30], max: [1.20, 0.95, 0.80]}

scene: scenes/handover.yaml           # table, bottle on it, mat drawn +-5 cm

models_dir: ../models
skills:
  grasp_bottle:
    type: gmr_dmp
    demos: [demos/grasp_bottle/*.mcap]
    params: {n_components: 6, schedule: parabolic, kp: 100.0, kd: 20.0, random_state: 0}
  bring_to_handover:
    type: gmr_dmp
    demos: [demos/bring_to_handover/*.mcap]
    params: {n_components: 8, schedule: parabolic, kp: 100.0, kd: 20.0, random_state: 0}
  take_bottle:
    type: gmr_dmp
    demos: [demos/take_bottle/*.mcap]
    params: {n_components: 6, schedule: parabolic, kp: 100.0, kd: 20.0, random_state: 0}
  carry_to_mat:
    type: gmr_dmp
    demos: [demos/carry_to_mat/*.mcap]
    params: {n_components: 8, schedule: parabolic, kp: 100.0, kd: 20.0, random_state: 0}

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
    on: {succeeded: bring_to_handover, check_failed: retry, retries_exhausted: failed}

  bring_to_handover:
    description: up and over to the handover pose, the bottle's centre at (0.80, -0.10, 0.05)
    skill: bring_to_handover
    arm: right
    goal:
      from: table                     # the table's centre + this: a fixed pose in the base frame
      offset: [0.0, -0.10, 0.305]   # the bottle's centre 3 cm below the gripper
      orientation_from: entry
    tolerances: {position_m: 0.005, orientation_deg: 3, speed_m_s: 0.02}
    timeout: 20
    monitors: {holding: {object: bottle}}
    checks: [{check: holding, object: bottle}]
    on: {succeeded: take_bottle}

  take_bottle:
    description: the left gripper turns to x up, z 45 deg right, and closes 3 cm below the bottle's centre
    skill: take_bottle
    arm: left
    goal:
      # the handover pose, 3 cm below the bottle's centre (6 cm under the right gripper);
      # a fixed pose, not `from: bottle`: the goal is checked for reach in the world at
      # the start, where the bottle still stands before the right arm
      from: table
      offset: [0.0, -0.10, 0.245]
      orientation_from: entry         # the left arm's start (z forward, x along +y) ...
      rotate:                         # ... turned to x up, then z 45 deg toward -y
        - {axis: z, deg: 90, frame: tool}
        - {axis: z, deg: -45, frame: world}
    tolerances: {position_m: 0.008, orientation_deg: 3, speed_m_s: 0.03}
    timeout: 15
    on_exit: [{gripper: close}]       # now both grippers hold the bottle
    checks:
      - {check: holding, object: bottle, arm: left}
      - {check: holding, object: bottle, arm: right}
    on: {succeeded: carry_to_mat}

  carry_to_mat:
    description: the right lets go and backs off while the left carries the bottle to 3 mm above the mat
    on_enter: [{gripper: open, arm: right}]   # the release: the left still holds the bottle
    motions:
      right:                          # straight back along its approach, and down a little
        goal: {from: entry, offset: [-0.12, -0.08, -0.02], orientation_from: entry}
        tolerances: {position_m: 0.01, orientation_deg: 3, speed_m_s: 0.03}
      left:
        skill: carry_to_mat
        goal:
          from: mat
          # bottle half height 0.11 + mat half height 0.0025 - the grasp 0.03 below the
          # bottle's centre + 3 mm: the bottle settles onto the mat when it is let go
          offset: [0.0, 0.0, 0.0855]
          orientation_from: entry
        tolerances: {position_m: 0.005, orientation_deg: 3, speed_m_s: 0.02}
    timeout: 20
    monitors: {holding: {object: bottle, arm: left}}
    checks:
      - {check: holding, object: bottle, arm: left}
      - {check: released, object: bottle, arm: right}
    on: {succeeded: release}

  release:
    description: the left lets go (the bottle settles onto the mat) and backs off up and out along its approach
    arm: left
    goal:
      from: entry
      offset: [-0.07, 0.07, 0.10]     # back along the gripper's z (45 deg), and up
      orientation_from: entry
    tolerances: {position_m: 0.01, orientation_deg: 3, speed_m_s: 0.03}
    timeout: 15
    on_enter: [{gripper: open}]
    checks:
      - {check: placed, object: bottle, on: mat, tolerance_m: 0.02}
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
