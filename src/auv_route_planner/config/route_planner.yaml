# Parameters of the route_planner node (auv_route_planner). Units in brackets.
/**/route_planner:
  ros__parameters:
    graph_file: ""            # GeoJSON waypoint graph; "" = installed config/mission_graph.geojson [-]
    solver: "bbo"             # default solver: bbo | exact | auto [-]
    objective: "priority"     # priority (max priority, eq. 6 tie-break) | paper (eq. 17 hybrid cost) [-]
    method: "improved"        # BBO variant: improved (budget-aware decode + local search) | strong (improved + stronger local search) | paper [-]
    population: 150           # BBO habitats nPop, 2..5000 (paper 6B: 150) [-]
    iterations: 300           # BBO iterations Iter_max, 1..100000 (paper 6B: 300) [-]
    stall_iterations: 0       # stop after this many iterations without improvement, 0..100000; 0 = never [-]
    keep_rate: 0.6            # fraction of best habitats kept each generation, 0..0.99 (paper: 0.6) [-]
    emigration: 0.2           # maximum emigration rate E, lambda = 1 - mu, 0.01..1 (paper: 0.2) [-]
    mutation: 0.8             # maximum mutation rate m_max (eq. 3), 0..1 (paper: 0.8) [-]
    seed: 0                   # seed of the node's random stream, drawn on by every request with seed -1 (seeded once at start), 0..2^31-1 [-]
    speed: 3.0                # vehicle speed V_AUV for eq. 4 edge times, 0.01..50 [m/s]
    time_limit: 10.0          # solver wall-time limit when a request's time_limit is 0, 0.01..3600 [s]
    auto_time_limit: 1.0      # exact-solver limit tried first by solver auto, 0.01..3600 [s]
    frame_id: "map"           # frame of route points and markers (the graph's frame) [-]
    service_introspection: "off"  # plan_route/_service_event: off | metadata | contents [-]
