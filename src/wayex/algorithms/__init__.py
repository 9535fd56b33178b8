"""RL algorithms: the WayEx target written once and the algorithms that carry it."""

from wayex.algorithms.buffers import WaypointReplayBuffer, WaypointReplayBufferSamples
from wayex.algorithms.targets import TargetMode, waypoint_floor, wayex_target
from wayex.algorithms.wayex_sac import WayExSAC

__all__ = ["TargetMode", "WayExSAC", "WaypointReplayBuffer", "WaypointReplayBufferSamples", "waypoint_floor", "wayex_target"]
