"""Costmaps from learned weights, the global planner and path metrics (Nav2 conventions)."""

from backend.planning.planner import PlannedPath, PlanningError, path_length, plan_cells, plan_path

__all__ = [
    "PlannedPath",
    "PlanningError",
    "path_length",
    "plan_cells",
    "plan_path",
]
