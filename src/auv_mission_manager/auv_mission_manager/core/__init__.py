"""Pure Python/numpy core of auv_mission_manager: no rclpy, no message types."""
