# A job written from docs/orchestrator.md only: objects the framework has never seen (a box,
# a coaster), servoed goals (no skills), the placed/upright/released checks, and a last
# state that moves both arms at once.
version: 1
name: box_on_coaster
description: pick a box from the table, set it on a coaster, let go (servoed goals, no skills)
robot: {type: sim_baxter, rate_hz: 100}
scene:
  objects:
    table: {shape: box, size: [0.70, 1.40, 0.05], position: [0.80, 0.0, -0.225]}
    coaster: {shape: cylinder, radius: 0.05, height: 0.01, on: table, xy: [0.72, -0.10]}
    box:
      shape: box
      size: [0.06, 0.06, 0.14]
      on: table
      xy: [0.72, -0.32]
      graspable: true
      range: {position: [0.02, 0.02]}
states:
  reach:
    arm: right
    goal: {from: box, offset: [0.0, 0.0, 0.03], orientation_from: entry}
    timeout: 10
    on_enter: [{gripper: open}]
    on_exit: [{gripper: close}]
    checks: [{check: holding, object: box}]
    on: {succeeded: lift}
  lift:
    arm: right
    goal: {from: entry, offset: [0.0, 0.0, 0.08]}
    monitors: {holding: {object: box}}
    on: {succeeded: carry}
  carry:
    arm: right
    goal: {from: coaster, offset: [0.0, 0.0, 0.185], orientation_from: entry}
    monitors: {holding: {object: box}}
    on: {succeeded: lower}
  lower:
    arm: right
    goal: {from: coaster, offset: [0.0, 0.0, 0.105], orientation_from: entry}
    tolerances: {position_m: 0.003}
    on_exit: [{gripper: open}]
    checks:
      - {check: placed, object: box, on: coaster, tolerance_m: 0.02}
      - {check: upright, object: box, max_deg: 10}
      - {check: released, object: box}
    on: {succeeded: retreat}
  retreat:
    motions:
      right: {goal: {from: entry, offset: [0.0, 0.0, 0.10]}}
      left: {goal: {from: entry, offset: [0.0, 0.0, 0.05]}}
    on: {succeeded: done}
initial: reach
final: {done: success, failed: failure}
