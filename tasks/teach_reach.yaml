# Teaching task for the reach_glass skill: calibrate from a mocap recording, then teleoperate the
# right arm from the operator's reach_glass session while recording one demonstration.
#
#   run-task tasks/teach_reach.yaml            # writes logs/teach/reach_glass.mcap and a run log
#
# The shipped sessions (tasks/sessions/) are the simulated operator's, regenerated bit for bit by
#   python -m hal.teleop sessions --task all --n 1 --start 14 --seed 0 --task-names \
#       --out tasks/sessions
# To teach from other recordings (MCAP, or a Vicon CSV calibration), point the file at them:
#   run-task tasks/teach_reach.yaml --set robot.mocap.calibration=CAL.mcap \
#       --set robot.mocap.session=SESSION.mcap --set states.teach.teach.record=OUT.mcap
version: 1
name: teach_reach_glass
description: record one reach_glass demonstration by teleoperation (METHOD §1-§5)

robot:
  type: sim_baxter
  rate_hz: 100
  mocap:
    calibration: sessions/reach_glass-calibration.mcap
    session: sessions/reach_glass.mcap
    scene_from_session: true        # bottle, glass and arm where the operator had them

scene: scenes/pour.yaml             # the objects (placed as the session says)

initial: teach
states:
  teach:
    arm: right
    teach: {mode: cartesian, record: ../logs/teach/reach_glass.mcap, align: true}
    timeout: 300
    on: {succeeded: done}

final:
  done: success
  failed: failure

logging: {dir: ../logs, telemetry_hz: 50, world_hz: 10, links_hz: 10}
