# The pouring world of METHOD.md §0/§9: a table, a bottle of water standing on it, an
# empty glass held upright by the left gripper. Poses in the robot base frame (m).
#
#   --set scene.objects.bottle.xy=[0.75,-0.40]                # where the bottle stands
#   --set scene.objects.bottle.range.position=[0.3,0.3]       # +- m drawn with --seed
#   --set scene.objects.glass.range.position=[0.1,0.1,0.0]    # moves the left gripper
#   --set scene.objects.bottle.container.content_ml=150
objects:
  table:
    shape: box
    size: [0.70, 1.40, 0.05]
    position: [0.80, 0.0, -0.225]     # top face at z = -0.20
    color: [0.55, 0.42, 0.30, 1.0]
  bottle:
    shape: cylinder
    radius: 0.035
    height: 0.22
    on: table
    xy: [0.75, -0.40]
    graspable: true
    mass: 0.45
    container: {capacity_ml: 250, content_ml: 200}   # ml of water
    color: [0.20, 0.55, 0.25, 0.8]
    range: {position: [0.10, 0.10]}
  glass:
    shape: cylinder
    radius: 0.045
    height: 0.10
    in: left_gripper
    graspable: true
    mass: 0.2
    container: {capacity_ml: 300, content_ml: 0}
    color: [0.75, 0.85, 0.95, 0.5]
    range: {position: [0.05, 0.05, 0.0]}
plugins:
  - plugin: liquid
# The demonstrated reach brings the bottle over the glass past its rim (the learned path
# brushes it by up to ~13 mm in the nominal and seeded worlds): their contact is allowed.
allowed_contacts:
  - [bottle, glass]
