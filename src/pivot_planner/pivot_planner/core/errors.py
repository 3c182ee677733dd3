"""Exception hierarchy of the planner core: every error names the problem and the bad value."""

__all__ = [
    'PivotPlannerError',
    'PartFileError',
    'InvalidMeshError',
    'NoStablePoseError',
    'InvalidArgumentError',
    'UnknownPoseError',
]


class PivotPlannerError(Exception):
    """Base class of every error raised by the planner core."""


class PartFileError(PivotPlannerError):
    """The part's mesh file is missing, unreadable, of an unknown format or empty."""


class InvalidMeshError(PivotPlannerError):
    """The mesh is not a valid polyhedral solid (NaN, open, non-manifold, several bodies, ...)."""


class NoStablePoseError(PivotPlannerError):
    """The part has no stable pose (its centre of gravity lies outside its convex hull)."""


class InvalidArgumentError(PivotPlannerError, ValueError):
    """An argument of a core function is out of its domain (negative friction, NaN, ...)."""


class UnknownPoseError(PivotPlannerError, KeyError):
    """A stable pose id does not name one of the part's stable poses."""

    def __str__(self):
        return str(self.args[0]) if self.args else ''
