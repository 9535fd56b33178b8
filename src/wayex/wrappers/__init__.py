"""Gymnasium wrappers, grouped by kind.

Reward wrappers: :class:`WaypointRewardWrapper` drives the waypoint rewarder (WayEx),
:class:`DenseRewardWrapper` pays the task's dense reward (SAC (D)). Observation wrappers:
:class:`GoalConditionedView` gives HER its goal-conditioned dict.
"""

from wayex.wrappers.dense import DenseRewardWrapper
from wayex.wrappers.goal import GoalConditionedView
from wayex.wrappers.waypoint import WaypointRewardWrapper

__all__ = ["DenseRewardWrapper", "GoalConditionedView", "WaypointRewardWrapper"]
