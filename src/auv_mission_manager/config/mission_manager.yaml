# Parameters of the mission_manager node (auv_mission_manager). Units per line.
/**:
  ros__parameters:
    graph_file: ""                 # mission graph GeoJSON; "" = auv_route_planner share/config/mission_graph.geojson
    speed: 3.0                     # vehicle speed v [m/s] (eq. 4)
    replan_rel_tol: 0.01           # relative leg overrun tolerated before the replan flag [-]
    replan_abs_tol: 5.0            # absolute leg overrun tolerated before the replan flag [s]
    divert_margin: 30.0            # go directly when fastest-to-destination + margin > remaining [s]
    route_reserve: 60.0            # time withheld from plan_route's budget for planning waits [s]
    route_reserve_fraction: 0.04   # fraction of the remaining time also withheld (detour slack) [-]
    reserve_prior_time: 3600.0     # prior weight of route_reserve_fraction in the measured overrun ratio (detour slack) [s]
    reclaim_slack: 60.0            # re-ask plan_route when the route leaves this much more unused time than planned; 0 = never [s]
    blocked_holds: 10              # holds at a waypoint with no usable path out, then re-route; 0 = fail at once [-]
    blocked_hold_time: 60.0        # duration of each such hold [s, mission time]
    fill_slack: 0.0                # re-ask plan_route when the route leaves this much unused (used only if more priority); 0 = never [s]
    optional_tasks: false          # ask plan_route for routes that may fly an edge without its task (false = every edge flown does its task) [-]
    skip_blocked_goals: true       # a leg goal (not the destination) covered by an obstacle that does not clear within path_planner hold_short_wait: stand off, then end the leg there with the task skipped (false = fly in and do it) [-]
    blocked_goal_wait: 300.0       # before that skip, hold blocked_hold_time at a time in front of the goal and ask again, up to this per leg; 0 = skip at once [s]
    path_retries: 1                # extra plan_path attempts for a leg without a usable path [-]
    max_path_failures: 3           # consecutive legs without a usable path before the mission fails [-]
    leg_timeout_factor: 3.0        # a leg fails after factor * expected + leg_timeout_abs [-]
    leg_timeout_abs: 600.0         # see leg_timeout_factor [s]
    override_reverse_edges: true   # measured corridor time also overrides the reverse edge [-]
    accept_violation: 15.0         # last attempt: a path with at most this violation is flown anyway [m]
    escape_violation: 60.0         # after max_path_failures legs: least-violation path flown up to this [m]
    arrival_radius: 10.0           # leg done within this distance of the leg goal [m]
    stop_speed: 0.05               # odom speed below which the vehicle counts as stopped [m/s]
    stop_time: 10.0                # moved on the new path, then stopped this long short of the goal -> plan_path from there [s, mission time]
    route_timeout: 20.0            # wall time per plan_route call before a retry [s]
    path_timeout: 10.0             # wall time per plan_path call before a retry [s]
    clock_timeout: 30.0            # wall time an accepted goal waits for the first /clock (use_sim_time) [s]
    service_retries: 2             # extra service calls after a timeout [-]
    tick_period: 0.05              # steady-clock supervision timer period [s]
    report_dir: ""                 # Table 2 log directory (JSON + CSV); "" = not written [path]
    route_solver: ""               # solver asked of plan_route: bbo | exact | auto | "" (planner's parameter)
    route_time_limit: 0.0          # solver time limit asked of plan_route; 0 = planner's parameter [s]
    seed: -1                       # seed sent to the planners (a leg's retry k sends seed + k); -1 = their own random streams [-]
    frame_id: "map"                # world frame of paths and status
    use_sim_time: true             # ROS time from /clock (vehicle_sim) [-]
