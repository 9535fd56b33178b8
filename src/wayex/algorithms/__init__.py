"""RL algorithms: the WayEx target written once and the algorithms that carry it, and the
baselines that need more than SB3 gives (MCAC's target and buffer, AWAC)."""

from wayex.algorithms.awac import AWAC, awac_weights
from wayex.algorithms.buffer_growth import grow_replay_buffer
from wayex.algorithms.buffers import WaypointReplayBuffer, WaypointReplayBufferSamples
from wayex.algorithms.demo_transitions import add_demonstrations
from wayex.algorithms.mcac import MCACSAC, MCReturnReplayBuffer, MCReturnReplayBufferSamples, mcac_target
from wayex.algorithms.targets import FloorOn, TargetMode, terminated_return_bound, waypoint_floor, wayex_target
from wayex.algorithms.train_log import DeviceLog, HostLog, TrainLog
from wayex.algorithms.wayex_base import WayExMixin
from wayex.algorithms.wayex_crossq import CrossQUpdate, WayExCrossQ
from wayex.algorithms.wayex_ddpg import WayExDDPG
from wayex.algorithms.wayex_sac import WayExSAC
from wayex.algorithms.wayex_td3 import WayExTD3
from wayex.algorithms.wayex_tqc import WayExTQC
from wayex.algorithms.waypoint_mc_buffer import WaypointMCReturnReplayBuffer, WaypointMCReturnReplayBufferSamples

__all__ = [
    "AWAC",
    "CrossQUpdate",
    "DeviceLog",
    "FloorOn",
    "HostLog",
    "MCACSAC",
    "MCReturnReplayBuffer",
    "MCReturnReplayBufferSamples",
    "TargetMode",
    "TrainLog",
    "WayExCrossQ",
    "WayExDDPG",
    "WayExMixin",
    "WayExSAC",
    "WayExTD3",
    "WayExTQC",
    "WaypointMCReturnReplayBuffer",
    "WaypointMCReturnReplayBufferSamples",
    "WaypointReplayBuffer",
    "WaypointReplayBufferSamples",
    "add_demonstrations",
    "awac_weights",
    "grow_replay_buffer",
    "mcac_target",
    "terminated_return_bound",
    "waypoint_floor",
    "wayex_target",
]
