# Franka Emika Panda: one 7-DoF arm with the Franka Hand (two prismatic fingers).
# Read by hal/sim/robot_description.py; registered as robot.type sim_panda
# (hal/sim/sim_panda.py). Field reference: docs/hal.md, "Adding a robot".
name: panda
description: Franka Emika Panda, one 7-DoF arm with the Franka Hand
model:
  urdf: panda_description/urdf/panda.urdf
  srdf: panda_description/srdf/panda.srdf
base: {position: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}   # on the table top, x forward
arms:
  arm:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5,
             panda_joint6, panda_joint7]
    # the SRDF's "default" state: hand pointing down, fingertip centre at about
    # (0.31, 0.0, 0.49) m
    home: [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]
    # limits: the URDF's (velocity 2.175 rad/s on joints 1-4, 2.61 on 5-7)
    gripper:
      frame: panda_hand_tcp  # the URDF's fingertip centre, 0.1034 m from the hand flange
      finger_joints: [panda_finger_joint1, panda_finger_joint2]
      max_width: 0.08       # m, each finger 0.04 (the URDF's upper limit)
      speed: 0.1            # m/s of finger distance (0.05 m/s per finger)
      radial_tolerance: 0.02
    # the operator's right hand steers it (Cartesian teleoperation only: joint mapping
    # is Baxter's S/E/W joints). The wrist is scaled about joint 2 (the shoulder's pitch,
    # 0.333 m above the base) by R_arm / H_arm; R_arm is the fingertip centre's farthest
    # from it, arm stretched (joint 4 at its upper limit, joint 6 at 160 deg): 0.933 m.
    teleop:
      hand: right
      shoulder: panda_joint2
      arm_length: 0.933
      workspace: [[0.15, 0.80], [-0.60, 0.60], [0.02, 0.80]]   # x, y, z, m: above the table
control:
  modes: [position, raw_position, velocity]
  velocity_timeout: 0.2
  position_speed: 0.3
collision:
  check: true
  static_joints: []
