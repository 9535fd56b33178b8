"""Gymnasium wrappers, grouped by kind: reward wrappers drive a rewarder over a task env."""

from wayex.wrappers.waypoint import WaypointRewardWrapper

__all__ = ["WaypointRewardWrapper"]
