# The pouring job of METHOD.md §0/§9: grasp the bottle with the right arm, bring it over
# the glass held by the left arm, pour. Skills are learned (on first use, then cached in
# ../models) from the teleoperated demonstrations in demos/.
#
#   run-task tasks/pour.yaml                 # nominal world
#   run-task tasks/pour.yaml --seed 7        # bottle +-10 cm, glass +-5 cm (scenes/pour.yaml)
#   run-task --schema                        # JSON Schema of this file
version: 1
name: pour
description: grasp the bottle, reach the glass, pour

robot:
  type: sim_baxter
  rate_hz: 100
  check_collisions: true
  workspace: {min: [0.25, -0.95, -0.30], max: [1.20, 0.95, 0.80]}

scene: scenes/pour.yaml               # table, bottle (200 ml) on it, glass in the left gripper

models_dir: ../models
skills:
  grasp_bottle:
    type: gmr_dmp
    demos: [demos/grasp_bottle/*.mcap]
    params: {n_components: 6, schedule: parabolic, kp: 100.0, kd: 20.0, random_state: 0}
  reach_glass:
    type: gmr_dmp
    demos: [demos/reach_glass/*.mcap]
    params: {n_components: 6, schedule: parabolic, kp: 100.0, kd: 20.0, random_state: 0}
  pour:
    type: gmr_dmp
    demos: [demos/pour/*.mcap]
    params: {n_components: 6, schedule: parabolic, kp: 100.0, kd: 20.0, random_state: 0}

initial: grasp_bottle
states:
  grasp_bottle:
    description: bottle position, grasp orientation R = Rx(90 deg) R_left (METHOD §9)
    skill: grasp_bottle
    arm: right
    goal:
      from: bottle
      offset: [0.0, 0.0, 0.03]        # grasp 3 cm above the bottle's centre
      orientation_from: left_gripper
      rotate: {axis: x, deg: 90, frame: world}
      free_yaw_deg: 45                # the bottle is grasped from any side: turned about z
                                      # only where the arm cannot reach it well, or free
    tolerances: {position_m: 0.01, orientation_deg: 3, speed_m_s: 0.03}
    timeout: 15
    on_enter: [{gripper: open}]
    on_exit: [{gripper: close}]
    checks: [{check: holding, object: bottle}]
    retries: 1
    on: {succeeded: reach_glass, check_failed: retry, retries_exhausted: failed}

  reach_glass:
    description: over the glass, offset by the bottle's encumbrance; follows the glass
    skill: reach_glass
    arm: right
    goal:
      from: left_gripper
      offset: [0.0, -0.10, 0.15]      # encumbrance: mouth over the glass after tilting
      rotate: {axis: x, deg: 90, frame: world}
      follow: true
    tolerances: {position_m: 0.01, orientation_deg: 3, speed_m_s: 0.03}
    timeout: 15
    monitors: {holding: {object: bottle}}
    on: {succeeded: pour}

  pour:
    description: position held, tilt the bottle 90 deg about the tool z toward the glass
    skill: pour
    arm: right
    goal:
      from: left_gripper
      offset: [0.0, -0.10, 0.15]
      orientation_from: entry
      rotate: {axis: z, deg: -90, frame: tool}
    tolerances: {position_m: 0.01, orientation_deg: 3, speed_m_s: 0.03}
    timeout: 20
    dwell: 3.0                        # s at the goal while the liquid flows
    monitors: {holding: {object: bottle}}
    checks:
      - {check: poured, into: glass, min_ml: 100}
      - {check: spilled, max_fraction: 0.05}
    on: {succeeded: done}

final:
  done: success
  failed: failure

logging:
  dir: ../logs                      # relative to this file: the repository's logs/
  telemetry_hz: 100
  world_hz: 20
  links_hz: 10
  flush_s: 1.0
