"""wayex: WayEx (waypoint exploration) — learn a goal-conditioned task from one state-only demonstration."""

__version__ = "0.1.0"
