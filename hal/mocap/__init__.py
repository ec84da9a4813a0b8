"""Motion-capture sessions: the in-memory recording, its MCAP and Vicon CSV files, replay."""

from hal.mocap.mcap_io import read_session_mcap, write_session_mcap
from hal.mocap.replay import ReplaySource
from hal.mocap.session import MocapSession, read_session
from hal.mocap.vicon_csv import read_vicon_csv, write_vicon_csv

__all__ = [
    "MocapSession",
    "ReplaySource",
    "read_session",
    "read_session_mcap",
    "read_vicon_csv",
    "write_session_mcap",
    "write_vicon_csv",
]
