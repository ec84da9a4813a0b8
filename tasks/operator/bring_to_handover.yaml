# The simulated operator's bring_to_handover demonstration (docs/handover.md): the right
# gripper holds the bottle as grasp_bottle leaves it (3 cm above its centre, gripper z
# forward, x up), lifts it 10 cm and brings it to the handover pose between the arms: the
# bottle's centre at (0.80, -0.10, 0.05) (the table's centre + (0.0, -0.10, 0.275)),
# 25 cm above the table, where the left gripper takes it (take_bottle.yaml).
version: 1
task: bring_to_handover
seed_stream: 20                    # SeedSequence([set seed, 20, index])
scene: ../scenes/handover.yaml
gripper: right_gripper

start:
  at: {frame: bottle, offset: [0.0, 0.0, 0.03]}
  orientation: {axes: {z: +x, x: +z}}
  holding: bottle                  # the set-up grasps it first, 3 cm above its centre
  grasp_offset: [0.0, 0.0, 0.03]

rest: {before: 0.5, after: 0.5}
steps:
  - move: {to: {frame: start, offset: [0.0, 0.0, 0.10]}, duration: 1.4}
  - move: {to: {frame: table, offset: [0.0, -0.10, 0.305]}, duration: 2.4}

vary:                              # per demonstration, drawn in this order
  positions:
    bottle: [0.05, 0.05]           # the scene's range
    table: [0.015, 0.015]           # moves the handover pose +- 1.5 cm (the bottle stays)
  durations: 0.15
