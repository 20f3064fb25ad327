# One local-path planning result (a row of the paper's Table 2 B).
std_msgs/Header header
uint32 route_id             # route the leg belongs to
uint32 call_no              # path-planner call number within the route
uint32 edge_id              # edge being flown
uint32 start_id             # edge start node
uint32 end_id               # edge end node
float64 violation           # collision + depth violation of the path (0 = collision free)
float64 cost                # path cost (flight time + penalties) [s]
float64 cpu_time            # planning time [s]
float64 flight_time         # planned flight time of the path [s]
float64 expected_time       # expected leg time from the route [s]
float64 available_time      # remaining budget after the leg [s]
float64 min_clearance       # smallest distance to any keep-out boundary along the path [m]
bool replan_flag            # the leg overran and a new route was requested
bool replanned_midleg       # the path was replanned during the leg (new or moved obstacle)
