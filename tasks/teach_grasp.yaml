# Teaching task for the grasp_bottle skill: calibrate from a mocap recording, then teleoperate the
# right arm from the operator's grasp_bottle session while recording one demonstration.
#
#   run-task tasks/teach_grasp.yaml            # writes logs/teach/grasp_bottle.mcap and a run log
#
# The shipped sessions (tasks/sessions/) are the simulated operator's, regenerated bit for bit by
#   python -m hal.teleop sessions --task all --n 1 --start 14 --seed 0 --task-names \
#       --out tasks/sessions
# To teach from other recordings (MCAP, or a Vicon CSV calibration), point the file at them:
#   run-task tasks/teach_grasp.yaml --set robot.mocap.calibration=CAL.mcap \
#       --set robot.mocap.session=SESSION.mcap --set states.teach.teach.record=OUT.mcap
version: 1
name: teach_grasp_bottle
description: record one grasp_bottle demonstration by teleoperation (METHOD §1-§5)

robot:
  type: sim_baxter
  rate_hz: 100
  mocap:
    calibration: sessions/grasp_bottle-calibration.mcap
    session: sessions/grasp_bottle.mcap
    scene_from_session: true        # bottle, glass and arm where the operator had them

scene: scenes/pour.yaml             # the objects (placed as the session says)

initial: teach
states:
  teach:
    arm: right
    teach: {mode: cartesian, record: ../logs/teach/grasp_bottle.mcap, align: true}
    timeout: 300
    on: {succeeded: done}

final:
  done: success
  failed: failure

logging: {dir: ../logs, telemetry_hz: 50, world_hz: 10, links_hz: 10}
