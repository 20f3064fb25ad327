"""Pure Python/numpy core of auv_route_planner: no rclpy, no message types."""
