"""The one exception type that user-caused problems raise, from the core to the edges."""

from __future__ import annotations

#: The kinds of :class:`TppError`, and what each means.
ERROR_KINDS = {
    'invalid_input': 'malformed request (NaN/inf, wrong number of points, bad option)',
    'robot_model': 'robot model file missing, malformed or physically invalid',
    'degenerate_path': 'path of zero length or with a point where it stops being a curve',
    'unreachable': 'a path point lies outside the arm workspace',
    'joint_limit': 'no inverse-kinematics branch keeps the whole path inside the joint limits',
    'singular': 'the path passes through (or too close to) a kinematic singularity',
    'torque_infeasible': 'the torque limits cannot hold or move the arm along the path',
}


class TppError(ValueError):
    """A problem the user can cause and fix: bad input, unreachable path, infeasible torques.

    Attributes
    ----------
    kind:
        One of :data:`ERROR_KINDS`.
    reason:
        A sentence a person understands.
    s:
        Path position (m) where the problem is, if it has one.
    joint:
        Name of the joint concerned, if one is.
    """

    def __init__(self, kind: str, reason: str, s: float | None = None,
                 joint: str | None = None):
        if kind not in ERROR_KINDS:
            raise ValueError(f'unknown TppError kind {kind!r}')
        self.kind = kind
        self.reason = reason
        self.s = None if s is None else float(s)
        self.joint = joint
        super().__init__(self.describe())

    def describe(self) -> str:
        """Return the reason with where it happened, e.g. ``... (at s = 0.412 m, joint_2)``."""
        where = []
        if self.s is not None:
            where.append(f's = {self.s:.4f} m')
        if self.joint is not None:
            where.append(self.joint)
        suffix = f" (at {', '.join(where)})" if where else ''
        return f'{self.kind}: {self.reason}{suffix}'
