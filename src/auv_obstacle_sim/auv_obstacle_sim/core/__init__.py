"""Pure Python/numpy core of auv_obstacle_sim: no rclpy, no message types."""
