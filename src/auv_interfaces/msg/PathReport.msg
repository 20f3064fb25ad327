# One local-path planning result (a row of the paper's Table 2 B).
# path_planner publishes one per plan; it fills what the PlanPath request carries (edge_id,
# expected_time) and its own figures. The PlanPath request has no route id, node ids or budget,
# so route_id, start_id, end_id and available_time are 0 (= unknown) in path_planner's reports.
std_msgs/Header header
uint32 route_id             # route the leg belongs to; 0 = unknown (path_planner)
uint32 call_no              # path-planner call number (path_planner: counts the node's plans, 1, 2, ...)
uint32 edge_id              # edge being flown
uint32 start_id             # edge start node; 0 = unknown (path_planner)
uint32 end_id               # edge end node; 0 = unknown (path_planner)
float64 violation           # collision + depth violation of the path (0 = collision free)
float64 cost                # path cost (flight time + penalties) [s]
float64 cpu_time            # planning time [s]
float64 flight_time         # planned flight time of the path [s]
float64 expected_time       # expected leg time from the route [s] (PlanPath.expected_time; 0 = unknown)
float64 available_time      # remaining budget after the leg [s]; 0 = unknown (path_planner)
float64 min_clearance       # smallest distance to any keep-out boundary along the path [m]
bool replan_flag            # predicted overrun: expected_time > 0 and the planned flight_time exceeds it (the mission manager decides on a new route)
bool replanned_midleg       # the path was replanned during the leg (new or moved obstacle)
float64[] convergence       # best path cost [s] per BBO iteration (PlanPath.convergence)
