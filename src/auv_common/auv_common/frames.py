"""Velocities between the world frame and the body frame of an odometry (REP 105: the twist of
a ``nav_msgs/Odometry`` is in its ``child_frame_id``; its pose orientation is the rotation world
<- child). The stack's world frame is ``map`` NED and the body ``base_link`` FRD, but the
rotation is the message's own, so any pair of frames it states is converted alike."""
from __future__ import annotations

import math

__all__ = ["world_from_body", "body_from_world", "odom_world_velocity"]


def _rotate(q, v, inverse: bool) -> tuple[float, float, float]:
    w, x, y, z = float(q.w), float(q.x), float(q.y), float(q.z)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not (math.isfinite(n) and n > 1e-12):
        return (math.nan, math.nan, math.nan)
    w, x, y, z = w / n, x / n, y / n, z / n
    if inverse:
        x, y, z = -x, -y, -z
    vx, vy, vz = float(v.x), float(v.y), float(v.z)
    # v' = v + 2 r x (r x v + w v), r = (x, y, z): the unit quaternion's rotation of v
    cx, cy, cz = y * vz - z * vy + w * vx, z * vx - x * vz + w * vy, x * vy - y * vx + w * vz
    return (vx + 2.0 * (y * cz - z * cy), vy + 2.0 * (z * cx - x * cz), vz + 2.0 * (x * cy - y * cx))


def world_from_body(q, v) -> tuple[float, float, float]:
    """The body-frame vector ``v`` (anything with ``x``, ``y``, ``z``: an odometry's
    ``twist.twist.linear``) in the world frame, by the orientation ``q`` (``w``, ``x``, ``y``,
    ``z``; world <- body, normalised here). NaNs when ``q`` has no finite non-zero norm."""
    return _rotate(q, v, inverse=False)


def body_from_world(q, v) -> tuple[float, float, float]:
    """The world-frame vector ``v`` in the body frame of the orientation ``q`` (world <- body):
    the inverse of :func:`world_from_body`."""
    return _rotate(q, v, inverse=True)


def odom_world_velocity(msg) -> tuple[float, float, float]:
    """The velocity of a ``nav_msgs/Odometry`` in its world frame (``header.frame_id``). REP 105:
    the twist is in ``child_frame_id``; a body frame (``base_link``, or none named: the stack's
    convention) is turned by the pose's orientation, while a twist whose ``child_frame_id`` is
    the world frame itself (a driver that publishes a world-frame velocity and says so) is
    taken as it is."""
    v = msg.twist.twist.linear
    if msg.child_frame_id and msg.child_frame_id == msg.header.frame_id:
        return (float(v.x), float(v.y), float(v.z))
    return world_from_body(msg.pose.pose.orientation, v)
