"""Local path planner: BBO-optimised 3-D B-spline paths around static, uncertain, moving and current-drifted obstacles; the plan_path service and CLI."""
