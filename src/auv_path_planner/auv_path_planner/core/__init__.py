"""Pure Python/numpy core of auv_path_planner: no rclpy, no message types."""
