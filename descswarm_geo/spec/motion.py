"""The ``motion`` key of an obstacle: how a polygon, circle, box, sphere or mesh moves.

One of three forms, chosen by its key (``docs/map-format.md``):

* ``velocity: [vx, vy(, vz)]`` and optionally ``yaw_rate`` (rad/s);
* ``waypoints: [[x, y(, z)], ...]`` with ``speed`` and ``loop``;
* ``keyframes: [[t, x, y(, z)(, yaw)], ...]``.

``reference`` (optional in each form) is the point the obstacle turns about
and whose position waypoints and keyframes give; by default the obstacle's
centroid in the map, and ``resolved.yaml`` writes the value used.
:func:`motion_rules` holds the rules that depend on the domain's dimension;
:func:`build_motion` makes the pose law (:mod:`descswarm_geo.geometry.motion`).
"""

from __future__ import annotations

from typing import Annotated, ClassVar

import annotated_types as at
from pydantic import BeforeValidator, model_validator

from ..limits import MAX_LENGTH, MAX_TIME
from ._types import Bool, Number, Point, Spec, by_key, fail, key, number, show

__all__ = ["Motion", "build_motion", "motion_rules"]

Speed = number(gt=0, le=MAX_LENGTH)
Rate = number(ge=-MAX_LENGTH, le=MAX_LENGTH)


def _vector(v):
    if not isinstance(v, (list, tuple)) or len(v) not in (2, 3):
        raise fail(f"expected [vx, vy] or [vx, vy, vz], got {show(v)}")
    return list(v)


Velocity = Annotated[list[Rate], BeforeValidator(_vector), at.Len(2, 3)]


def _points(v):
    if not isinstance(v, (list, tuple)):
        raise fail(f"expected a list of points, got {show(v)}")
    if len(v) < 2:
        raise fail(f"needs at least 2 waypoints, got {len(v)}")
    return list(v)


def _rows(v):
    if not isinstance(v, (list, tuple)):
        raise fail(f"expected a list of [t, x, y(, z)(, yaw)] rows, got {show(v)}")
    if len(v) < 2:
        raise fail(f"needs at least 2 keyframes, got {len(v)}")
    for j, row in enumerate(v):
        if not isinstance(row, (list, tuple)) or len(row) not in (3, 4, 5):
            raise fail(f"expected [t, x, y(, z)(, yaw)], got {show(row)}", (j,))
    return list(v)


Row = Annotated[list[Number], at.Len(3, 5)]


class _Law(Spec):
    reference: Point | None = key(
        None, "point the obstacle turns about and that waypoints / keyframes place "
        "(default: its centroid in the map)"
    )


class VelocityMotion(_Law):
    kind: ClassVar[str] = "velocity"
    velocity: Velocity = key(..., "constant velocity [vx, vy(, vz)], map units per second")
    yaw_rate: Rate = key(0.0, "turn rate about the reference point, rad/s (about z in 3-D)")


class WaypointMotion(_Law):
    kind: ClassVar[str] = "waypoints"
    waypoints: Annotated[list[Point], BeforeValidator(_points), at.MinLen(2)] = key(
        ..., "the reference point's path [[x, y(, z)], ...]; it starts at the first point"
    )
    speed: Speed = key(..., "speed along the path, > 0, map units per second")
    loop: Bool = key(False, "go back to the first point and round again (false: stop at the end)")


class KeyframeMotion(_Law):
    kind: ClassVar[str] = "keyframes"
    keyframes: Annotated[list[Row], BeforeValidator(_rows), at.MinLen(2)] = key(
        ..., "rows [t, x, y(, z)(, yaw)]: the reference point's position (and yaw, rad) at "
        "time t, linear in between, held before the first and after the last"
    )

    @model_validator(mode="after")
    def _times(self):
        ts = [r[0] for r in self.keyframes]
        for j in range(1, len(ts)):
            if not ts[j] > ts[j - 1]:
                raise fail(f"times must increase, got {ts[j - 1]:g} then {ts[j]:g}",
                           ("keyframes", j, 0))
        if not all(0 <= t <= MAX_TIME for t in ts):
            raise fail(f"times must be in [0, {MAX_TIME:g}], got {ts}", ("keyframes",))
        if len({len(r) for r in self.keyframes}) != 1:
            raise fail("every row needs the same number of entries", ("keyframes",))
        return self


Motion = by_key(velocity=VelocityMotion, waypoints=WaypointMotion, keyframes=KeyframeMotion)


def motion_rules(motion, dim, where):
    """The dimension's rules on one checked ``motion`` (``where``: its key path)."""
    if motion is None:
        return
    if motion.reference is not None and len(motion.reference) != dim:
        raise fail(f"expected {dim} coordinates (the domain is {dim}-D), got "
                   f"{len(motion.reference)}", (*where, "reference"))
    if motion.kind == "velocity" and len(motion.velocity) != dim:
        raise fail(f"expected {dim} components (the domain is {dim}-D), got "
                   f"{len(motion.velocity)}", (*where, "velocity"))
    if motion.kind == "waypoints":
        for j, p in enumerate(motion.waypoints):
            if len(p) != dim:
                raise fail(f"expected {dim} coordinates (the domain is {dim}-D), got {len(p)}",
                           (*where, "waypoints", j))
        path = motion.waypoints + (motion.waypoints[:1] if motion.loop else [])
        if all(p == path[0] for p in path):
            raise fail("the path has length 0 (all waypoints are the same point)",
                       (*where, "waypoints"))
    if motion.kind == "keyframes":
        n = len(motion.keyframes[0])
        if n not in (dim + 1, dim + 2):
            form = "[t, x, y(, yaw)]" if dim == 2 else "[t, x, y, z(, yaw)]"
            raise fail(f"expected rows {form} in {dim}-D, got {n} entries",
                       (*where, "keyframes", 0))


def build_motion(motion, reference, dim):
    """The pose law of a checked ``motion`` (None: none), turning about ``reference`` ``(m,)``."""
    import numpy as np

    from ..geometry import motion as laws

    if motion is None:
        return None
    ref = np.asarray(motion.reference if motion.reference is not None else reference, float)
    if motion.kind == "velocity":
        return laws.ConstantVelocity(ref, velocity=np.array(motion.velocity, float),
                                     yaw_rate=motion.yaw_rate)
    if motion.kind == "waypoints":
        return laws.Waypoints(ref, points=np.array(motion.waypoints, float), speed=motion.speed,
                              loop=motion.loop)
    rows = np.array(motion.keyframes, dtype=float)
    yaws = rows[:, dim + 1] if rows.shape[1] == dim + 2 else None
    return laws.Keyframes(ref, times=rows[:, 0], positions=rows[:, 1:dim + 1], yaws=yaws)
