# The Panda's table: a Franka Panda (robot.type sim_panda) standing on a table top, a
# bottle within its reach. Poses in the robot base frame (m): x forward, z up, the table
# top at z = 0 (the Panda's base, hal/sim/robots/panda.yaml, stands on it).
#
#   --set scene.objects.bottle.xy=[0.50,0.10]                 # where the bottle stands
#   --set scene.objects.bottle.range.position=[0.05,0.05]     # +- m drawn with --seed
objects:
  table:
    shape: box
    size: [0.90, 1.20, 0.04]
    position: [0.30, 0.0, -0.02]      # top face at z = 0
    color: [0.55, 0.42, 0.30, 1.0]
  bottle:
    shape: cylinder
    radius: 0.03
    height: 0.20
    on: table
    xy: [0.50, 0.10]
    graspable: true
    mass: 0.4
    color: [0.20, 0.55, 0.25, 0.8]
    range: {position: [0.05, 0.05]}
