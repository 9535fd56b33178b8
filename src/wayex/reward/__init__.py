"""The waypoint reward of WayEx (§III-C): pure numpy, no Gymnasium or SB3."""

from wayex.reward.config import WaypointRewardConfig
from wayex.reward.rewarder import WaypointRewarder, WaypointScore, waypoint_values

__all__ = ["WaypointRewardConfig", "WaypointRewarder", "WaypointScore", "waypoint_values"]
