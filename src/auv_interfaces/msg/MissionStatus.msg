# Mission manager state (published transient-local on mission/status).
uint8 STATE_IDLE=0
uint8 STATE_PLANNING_ROUTE=1
uint8 STATE_PLANNING_PATH=2
uint8 STATE_FOLLOWING=3
uint8 STATE_REPLANNING=4
uint8 STATE_DONE=5
uint8 STATE_FAILED=6
uint8 STATE_ABORTED=7
std_msgs/Header header
uint8 state                    # STATE_*
string state_name              # the state as text
uint32 current_node_id         # last waypoint reached (not the goal of a leg that ended short of it: see the result's cut_short)
uint32 next_node_id            # waypoint being flown to (== current when not flying)
float64 budget                 # mission budget [s]
float64 elapsed_time           # mission time used so far [s]
float64 remaining_time         # budget - elapsed [s]
uint32 route_calls             # plan_route calls so far
uint32 path_calls              # plan_path calls so far
uint32 replans                 # replan flags raised so far
uint32 tasks_done              # tasks completed so far
float64 priority_collected     # priority collected so far
uint32[] route                 # current route node ids
uint32[] visited               # waypoints visited so far, in order
string message                 # last event, human-readable
float64 task_end_time          # mission clock (ROS time) [s] at which the task or hold in progress ends; 0 (the default) or NaN: none. vehicle_sim runs its fast clock only up to it
