"""Global route planner: BBO (and an exact MILP mode) over a 3-D waypoint graph whose edges carry tasks; the plan_route service and CLI."""
