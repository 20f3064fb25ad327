import math

import numpy as np
import pytest
from geometry_msgs.msg import Quaternion, Vector3
from scipy.spatial.transform import Rotation

from auv_common.frames import body_from_world, odom_world_velocity, world_from_body


def test_rotations_match_scipy_and_invert_each_other():
    rng = np.random.default_rng(3)
    for _ in range(200):
        qv = rng.normal(size=4) * rng.uniform(0.1, 10.0)          # not normalised: normalised there
        q = Quaternion(w=qv[0], x=qv[1], y=qv[2], z=qv[3])
        v = rng.normal(size=3) * 5.0
        world = world_from_body(q, Vector3(x=v[0], y=v[1], z=v[2]))
        ref = Rotation.from_quat([qv[1], qv[2], qv[3], qv[0]]).apply(v)
        assert np.allclose(world, ref, atol=1e-9)
        back = body_from_world(q, Vector3(x=world[0], y=world[1], z=world[2]))
        assert np.allclose(back, v, atol=1e-9)


def test_a_vehicle_heading_east_flying_forward_moves_east_in_ned():
    yaw = math.pi / 2            # NED <- FRD: yaw from north toward east
    q = Quaternion(w=math.cos(yaw / 2), z=math.sin(yaw / 2))
    assert world_from_body(q, Vector3(x=3.0)) == pytest.approx((0.0, 3.0, 0.0), abs=1e-12)
    assert body_from_world(q, Vector3(y=3.0)) == pytest.approx((3.0, 0.0, 0.0), abs=1e-12)


def test_no_orientation_gives_nans():
    for q in (Quaternion(w=0.0), Quaternion(w=math.nan)):
        assert all(math.isnan(c) for c in world_from_body(q, Vector3(x=1.0)))


def test_an_odometry_twist_is_read_in_its_child_frame():
    """REP 105: the twist is in child_frame_id. A body frame is turned by the orientation; a
    twist whose child_frame_id is the world frame (a driver publishing a world-frame velocity
    and saying so) was turned too, into a wrong direction; it is taken as it is now."""
    from nav_msgs.msg import Odometry
    yaw = math.pi / 2
    o = Odometry()
    o.header.frame_id, o.child_frame_id = "map", "base_link"
    o.pose.pose.orientation = Quaternion(w=math.cos(yaw / 2), z=math.sin(yaw / 2))
    o.twist.twist.linear = Vector3(x=3.0)
    assert odom_world_velocity(o) == pytest.approx((0.0, 3.0, 0.0), abs=1e-12)
    o.child_frame_id = ""                    # none named: the body frame (the stack's convention)
    assert odom_world_velocity(o) == pytest.approx((0.0, 3.0, 0.0), abs=1e-12)
    o.child_frame_id = "map"
    assert odom_world_velocity(o) == (3.0, 0.0, 0.0)
