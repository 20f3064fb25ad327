"""Mission manager: flies the route leg by leg, raises the replan flag on overrun and re-plans the route; the simulated mission (main job) and its bringup."""
