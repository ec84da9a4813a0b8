"""Motion-capture sessions: the in-memory recording, its MCAP and Vicon CSV files, ROS 2
bags, BVH and C3D files read through a mapping file, replay."""

from hal.mocap.bvh_io import read_bvh_session
from hal.mocap.c3d_io import read_c3d_session
from hal.mocap.mapping import MocapMapping, read_mapping
from hal.mocap.mcap_io import read_session_mcap, write_session_mcap
from hal.mocap.replay import ReplaySource
from hal.mocap.rosbag2_io import read_rosbag2_session
from hal.mocap.session import MocapSession, read_session
from hal.mocap.vicon_csv import read_vicon_csv, write_vicon_csv

__all__ = [
    "MocapMapping",
    "MocapSession",
    "ReplaySource",
    "read_bvh_session",
    "read_c3d_session",
    "read_mapping",
    "read_rosbag2_session",
    "read_session",
    "read_session_mcap",
    "read_vicon_csv",
    "write_session_mcap",
    "write_vicon_csv",
]
