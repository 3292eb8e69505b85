"""Errors raised by the planning stage."""

from __future__ import annotations

from floorline.errors import FloorlineError, InputError


class PlanningError(FloorlineError):
    """A planning failure that is not the user's input (e.g. no path exists)."""


class PlanningInputError(InputError):
    """Bad planning input: a waypoint array, a parameter value."""


class GlobalPlanError(PlanningError, PlanningInputError):
    """The global route cannot be planned for the given start, goal and map (the CLI exits 2)."""


class OffMapError(GlobalPlanError):
    """The start or the goal lies outside the planning grid."""


class InWallError(GlobalPlanError):
    """The start or the goal lies inside a wall, an obstacle or unknown space, or too far from free space."""


class UnreachableGoalError(GlobalPlanError):
    """No collision-free route joins the start and the goal on the planning grid."""
