"""Watching runs: a self-contained browser page (``write_view``) and videos (``write_video``),
drawn from run folders alone (the stored poses; the robot is never reloaded)."""

from .page import write_study_view, write_view

__all__ = ["write_view", "write_study_view"]
