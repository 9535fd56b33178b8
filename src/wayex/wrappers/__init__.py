"""Gymnasium wrappers, grouped by kind.

Reward wrappers: :class:`WaypointRewardWrapper` drives the waypoint rewarder (WayEx),
:class:`DenseRewardWrapper` pays the task's dense reward (SAC (D)). Observation wrappers:
:class:`GoalConditionedView` gives HER its goal-conditioned dict, :class:`WaypointObservationWrapper`
lets WayEx's policy and critics see the waypoint score (with :class:`WaypointObservationPolicy`
for acting on the task env's own observations). Start wrappers: :class:`DemoStartWrapper` starts
a share of the training episodes from later demonstration states (``--demo-starts``),
:class:`ForwardPlacementWrapper` places a share of them at the forward curriculum's placements
(``--forward-share``).
"""

from wayex.wrappers.demo_start import DemoStartWrapper
from wayex.wrappers.dense import DenseRewardWrapper
from wayex.wrappers.forward_placement import ForwardPlacementWrapper
from wayex.wrappers.goal import GoalConditionedView
from wayex.wrappers.waypoint import WaypointRewardWrapper
from wayex.wrappers.waypoint_observation import WaypointObservationPolicy, WaypointObservationWrapper

__all__ = [
    "DemoStartWrapper",
    "DenseRewardWrapper",
    "ForwardPlacementWrapper",
    "GoalConditionedView",
    "WaypointObservationPolicy",
    "WaypointObservationWrapper",
    "WaypointRewardWrapper",
]
