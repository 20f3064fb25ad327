"""Messages <-> core dataclasses for auv_obstacle_sim (pure functions; message types, no rclpy).

Frames: world ``map`` NED; vehicle ``base_link`` FRD; the vehicle orientation quaternion is the
rotation NED <- FRD with yaw (heading) and pitch, roll 0 (q = qz(yaw) * qy(pitch)); the
odometry's twist is in the body frame (REP 105).
"""

from __future__ import annotations

import math

import numpy as np
from auv_interfaces.msg import ObstacleTrack, ObstacleTracks, SonarContact, SonarContacts
from auv_common.frames import body_from_world, odom_world_velocity
from auv_common.stamps import sec_to_time as sec_to_stamp, time_to_sec as stamp_to_sec
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Quaternion, Vector3
from nav_msgs.msg import Odometry, Path
from visualization_msgs.msg import Marker, MarkerArray

from .core.tracks import EstimatorStats, TrackArrays
from .core.sonar import Ping, Pose
from .core.vehicle import VehicleState
from .core.world import Truth

__all__ = [
    "sec_to_stamp", "stamp_to_sec", "quaternion_from_yaw_pitch", "quaternion_world_from_sonar",
    "yaw_pitch_from_quaternion", "odom_to_pose", "vehicle_state_to_odom", "ping_to_msg", "msg_to_ping", "truth_to_msg",
    "tracks_to_msg", "tracks_to_markers", "path_to_points", "route_to_legs",
    "stats_to_diagnostics", "msg_tracks_to_arrays",
]


def quaternion_from_yaw_pitch(yaw: float, pitch: float = 0.0) -> Quaternion:
    """Orientation NED <- FRD for ``yaw``, ``pitch`` [rad] (roll 0)."""
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    # qz(yaw) * qy(pitch)
    return Quaternion(w=cy * cp, x=-sy * sp, y=cy * sp, z=sy * cp)


def quaternion_world_from_sonar(yaw: float, pitch: float = 0.0) -> Quaternion:
    """Orientation NED <- FLU of the sonar frame on a vehicle at ``yaw``, ``pitch`` [rad]: the
    body's NED <- FRD rotation times the half turn about x that takes FLU to FRD (ZYX Euler angles
    yaw, pitch, roll pi), so that a contact's FLU vector rotated by it points at the contact in the
    world. Its yaw and pitch (:func:`yaw_pitch_from_quaternion`, roll ignored) are the vehicle's:
    a driver that publishes the body's NED <- FRD attitude is read the same."""
    q = quaternion_from_yaw_pitch(yaw, pitch)
    return Quaternion(w=-q.x, x=q.w, y=q.z, z=-q.y)     # q * (0, 1, 0, 0)


def yaw_pitch_from_quaternion(q: Quaternion) -> tuple[float, float]:
    """(yaw, pitch) [rad] of a NED <- FRD orientation (ZYX Euler angles; roll ignored: also of the
    sonar's NED <- FLU, :func:`quaternion_world_from_sonar`)."""
    w, x, y, z = q.w, q.x, q.y, q.z
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not math.isfinite(n) or n < 1e-12:
        return float("nan"), float("nan")
    w, x, y, z = w / n, x / n, y / n, z / n
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return yaw, pitch


def odom_to_pose(msg: Odometry) -> tuple[float, Pose, np.ndarray]:
    """(stamp [s], Pose, velocity NED [m/s]) of an Odometry: its twist is in ``child_frame_id``
    (REP 105), the body frame turned into ``map`` by the pose's orientation
    (``auv_common.frames.odom_world_velocity``)."""
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    yaw, pitch = yaw_pitch_from_quaternion(q)
    return (stamp_to_sec(msg.header.stamp), Pose([p.x, p.y, p.z], yaw, pitch),
            np.array(odom_world_velocity(msg), dtype=float))


def vehicle_state_to_odom(state: VehicleState, t: float, frame_id: str = "map",
                          child_frame_id: str = "base_link") -> Odometry:
    """Odometry of a vehicle state at ``t`` [s]; the twist is the velocity in the body frame
    (``child_frame_id`` FRD, REP 105: forward, starboard, down)."""
    msg = Odometry()
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    p = state.pose.position
    msg.pose.pose.position = Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
    q = msg.pose.pose.orientation = quaternion_from_yaw_pitch(state.pose.yaw, state.pose.pitch)
    v = state.velocity
    b = body_from_world(q, Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2])))
    msg.twist.twist.linear = Vector3(x=b[0], y=b[1], z=b[2])
    return msg


def ping_to_msg(ping: Ping, frame_id: str = "sonar", world_frame_id: str = "map") -> SonarContacts:
    """SonarContacts of a Ping (``truth_id`` is not published)."""
    msg = SonarContacts()
    msg.header.stamp = sec_to_stamp(ping.stamp)
    msg.header.frame_id = frame_id
    msg.ping_id = int(ping.ping_id) & 0xFFFFFFFF
    p = ping.sensor_pose.position
    msg.sensor_pose.position = Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
    msg.sensor_pose.orientation = quaternion_world_from_sonar(ping.sensor_pose.yaw, ping.sensor_pose.pitch)
    msg.world_frame_id = world_frame_id
    msg.max_range = float(ping.max_range)
    msg.horizontal_fov = float(ping.horizontal_fov)
    msg.vertical_fov = float(ping.vertical_fov)
    cols = [np.asarray(getattr(ping, n), float) for n in
            ("range", "bearing", "elevation", "radius", "range_sigma", "bearing_sigma",
             "elevation_sigma", "radius_sigma", "intensity")]
    msg.contacts = [SonarContact(range=float(r), bearing=float(b), elevation=float(e),
                                 radius=float(rad), range_sigma=float(sr), bearing_sigma=float(sb),
                                 elevation_sigma=float(se), radius_sigma=float(srad),
                                 intensity=float(i))
                    for r, b, e, rad, sr, sb, se, srad, i in zip(*cols)]
    return msg


def msg_to_ping(msg: SonarContacts) -> Ping:
    """Ping of a SonarContacts message (no validation: the estimator validates and counts)."""
    o = msg.sensor_pose.orientation
    yaw, pitch = yaw_pitch_from_quaternion(o)
    p = msg.sensor_pose.position
    c = msg.contacts
    arr = lambda name: np.array([getattr(x, name) for x in c], dtype=float)  # noqa: E731
    return Ping(stamp=stamp_to_sec(msg.header.stamp), ping_id=int(msg.ping_id),
                sensor_pose=Pose([p.x, p.y, p.z], yaw, pitch), max_range=float(msg.max_range),
                horizontal_fov=float(msg.horizontal_fov), vertical_fov=float(msg.vertical_fov),
                range=arr("range"), bearing=arr("bearing"), elevation=arr("elevation"),
                radius=arr("radius"), range_sigma=arr("range_sigma"),
                bearing_sigma=arr("bearing_sigma"), elevation_sigma=arr("elevation_sigma"),
                radius_sigma=arr("radius_sigma"), intensity=arr("intensity"),
                world_frame=str(msg.world_frame_id))


def truth_to_msg(truth: Truth, frame_id: str = "map") -> ObstacleTracks:
    """Ground truth as ObstacleTracks (``track_id`` = obstacle id, ``confirmed`` = true)."""
    msg = ObstacleTracks()
    msg.header.stamp = sec_to_stamp(truth.t)
    msg.header.frame_id = frame_id
    # (plain Python numbers from tolist(): at 200x sonar_sim publishes this some 60 times a wall
    # second; the unset fields keep their zero defaults)
    msg.tracks = [ObstacleTrack(track_id=i, kind=k, position=Point(x=p[0], y=p[1], z=p[2]),
                                velocity=Vector3(x=v[0], y=v[1], z=v[2]), radius=r, confirmed=True)
                  for i, k, p, v, r in zip((truth.ids & 0xFFFFFFFF).tolist(), truth.kinds.tolist(),
                                           truth.positions.tolist(), truth.velocities.tolist(),
                                           truth.radii.tolist())]
    return msg


def tracks_to_msg(tracks: TrackArrays, stats: EstimatorStats | None = None,
                  frame_id: str = "map") -> ObstacleTracks:
    """ObstacleTracks of the estimator's TrackArrays (+ drop counters).

    Each track carries the filter's own noise model: ``process_noise`` = q_a [m^2/s^3] and
    ``position_diffusion`` = the eq. 11 random walk [m^2/s] (``TrackArrays.diffusion``).
    """
    msg = ObstacleTracks()
    msg.header.stamp = sec_to_stamp(tracks.t_ref)
    msg.header.frame_id = frame_id
    # (plain Python numbers from tolist(), the covariance rows as float64 arrays: at 200x the
    # estimator publishes this for every ping, some 200 times a wall second)
    f, n = (lambda a: np.asarray(a, dtype=float).tolist()), (lambda a: np.asarray(a).astype(int).tolist())
    msg.tracks = [ObstacleTrack(track_id=i, kind=k, position=Point(x=p[0], y=p[1], z=p[2]),
                                velocity=Vector3(x=v[0], y=v[1], z=v[2]), radius=r, radius_sigma=rs,
                                covariance=c, process_noise=q, position_diffusion=d, age=a, hits=h,
                                misses=m, confirmed=ok)
                  for i, k, p, v, r, rs, c, q, d, a, h, m, ok in zip(
                      n(np.asarray(tracks.ids, dtype=np.int64) & 0xFFFFFFFF), n(tracks.kind), f(tracks.position),
                      f(tracks.velocity), f(tracks.radius), f(tracks.radius_sigma),
                      np.asarray(tracks.covariance, dtype=np.float64).reshape(-1, 36), f(tracks.process_noise),
                      f(tracks.diffusion), f(tracks.age), n(tracks.hits), n(tracks.misses),
                      np.asarray(tracks.confirmed, dtype=bool).tolist())]
    if stats is not None:
        msg.pings_processed = int(stats.pings_processed)
        msg.contacts_dropped = int(stats.contacts_dropped)
        msg.pings_dropped = int(stats.pings_dropped)
    return msg


def msg_tracks_to_arrays(msg: ObstacleTracks) -> TrackArrays:
    """TrackArrays of an ObstacleTracks message (inverse of :func:`tracks_to_msg`).

    ``process_noise``/``diffusion`` are the messages' ``process_noise``/``position_diffusion``
    as given (0 or NaN when the producer did not fill them).
    """
    tr = msg.tracks
    n = len(tr)
    if n == 0:
        return TrackArrays.empty(stamp_to_sec(msg.header.stamp))
    return TrackArrays(
        t_ref=stamp_to_sec(msg.header.stamp),
        ids=np.array([t.track_id for t in tr], dtype=np.int64),
        position=np.array([[t.position.x, t.position.y, t.position.z] for t in tr]),
        velocity=np.array([[t.velocity.x, t.velocity.y, t.velocity.z] for t in tr]),
        covariance=np.array([np.asarray(t.covariance, float).reshape(6, 6) for t in tr]),
        radius=np.array([t.radius for t in tr]), radius_sigma=np.array([t.radius_sigma for t in tr]),
        process_noise=np.array([t.process_noise for t in tr], dtype=float),
        diffusion=np.array([t.position_diffusion for t in tr], dtype=float),
        kind=np.array([t.kind for t in tr], dtype=np.int64), age=np.array([t.age for t in tr]),
        hits=np.array([t.hits for t in tr], dtype=np.int64),
        misses=np.array([t.misses for t in tr], dtype=np.int64),
        confirmed=np.array([t.confirmed for t in tr], dtype=bool))


def tracks_to_markers(tracks: TrackArrays, frame_id: str = "map", ns: str = "obstacles",
                      k_sigma: float = 3.0) -> MarkerArray:
    """Spheres (radius) and text ids of the tracks; a DELETEALL first so stale ones vanish.

    Marker poses are in ``frame_id`` (NED); confirmed tracks are red, tentative grey.
    """
    out = MarkerArray()
    stamp = sec_to_stamp(tracks.t_ref)
    clear = Marker()
    clear.header.frame_id = frame_id
    clear.header.stamp = stamp
    clear.ns = ns
    clear.action = Marker.DELETEALL
    out.markers.append(clear)
    for i in range(tracks.n):
        p = tracks.position[i]
        sig = math.sqrt(max(float(np.max(np.diag(tracks.covariance[i])[:3])), 0.0))
        d = 2.0 * (float(tracks.radius[i]) + k_sigma * sig)
        m = Marker()
        m.header.frame_id = frame_id
        m.header.stamp = stamp
        m.ns = ns
        m.id = 2 * i
        m.type = Marker.SPHERE
        m.action = Marker.ADD
        m.pose.position = Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
        m.pose.orientation.w = 1.0
        m.scale = Vector3(x=max(d, 0.1), y=max(d, 0.1), z=max(d, 0.1))
        conf = bool(tracks.confirmed[i])
        m.color.r, m.color.g, m.color.b, m.color.a = (0.9, 0.1, 0.1, 0.5) if conf else (0.6, 0.6, 0.6, 0.3)
        out.markers.append(m)
        t = Marker()
        t.header = m.header
        t.ns = ns + "_ids"
        t.id = 2 * i + 1
        t.type = Marker.TEXT_VIEW_FACING
        t.action = Marker.ADD
        t.pose.position = Point(x=float(p[0]), y=float(p[1]), z=float(p[2]) - 0.5 * d - 2.0)
        t.pose.orientation.w = 1.0
        t.scale.z = 10.0
        t.color.r = t.color.g = t.color.b = t.color.a = 1.0
        t.text = f"{int(tracks.ids[i])}"
        out.markers.append(t)
    return out


def path_to_points(msg: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(points [N, 3] [m], times [N] [s] or None when the poses are not stamped increasingly)."""
    pts = np.array([[ps.pose.position.x, ps.pose.position.y, ps.pose.position.z]
                    for ps in msg.poses], dtype=float).reshape(-1, 3)
    times = np.array([stamp_to_sec(ps.header.stamp) for ps in msg.poses], dtype=float)
    if times.size == 0 or np.all(times == 0) or np.any(np.diff(times) < 0):
        return pts, None
    return pts, times


def route_to_legs(msg, t_depart: float) -> list[tuple[int, np.ndarray, np.ndarray, float]]:
    """Legs of an auv_interfaces/Route: (edge_id, start [3], goal [3], departure time [s]).

    Departure times are ``t_depart`` plus the cumulative expected leg times.
    """
    pts = [np.array([p.x, p.y, p.z], dtype=float) for p in msg.points]
    leg_times = list(msg.leg_times)
    edges = list(msg.edge_ids)
    out = []
    t = float(t_depart)
    for i in range(len(pts) - 1):
        eid = int(edges[i]) if i < len(edges) else -1 - i
        out.append((eid, pts[i], pts[i + 1], t))
        lt = float(leg_times[i]) if i < len(leg_times) else float(np.linalg.norm(pts[i + 1] - pts[i]) / 3.0)
        t += lt if math.isfinite(lt) and lt > 0 else 0.0
    return out


def stats_to_diagnostics(name: str, hardware_id: str, values: dict, t: float,
                         level: int = 0, message: str = "ok") -> DiagnosticArray:
    """One DiagnosticStatus with the given key/values."""
    arr = DiagnosticArray()
    arr.header.stamp = sec_to_stamp(t)
    st = DiagnosticStatus(level=bytes([level]) if isinstance(DiagnosticStatus().level, bytes) else level,
                          name=name, message=message, hardware_id=hardware_id)
    st.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    arr.status.append(st)
    return arr
