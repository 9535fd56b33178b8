"""Scripted demonstration sources, one module per task family."""

from wayex.experts.recording import record_demos

__all__ = ["record_demos"]
