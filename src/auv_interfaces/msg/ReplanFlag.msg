# Raised by the mission manager when a leg overran its expected time (paper section 5, Fig. 5),
# when the rest of the route no longer fits the remaining time, or when an edge is blocked.
std_msgs/Header header
bool replan                 # true: a new route is requested
uint32 at_node_id           # waypoint where the decision was made (new route start)
uint32 edge_id              # edge whose leg overran
float64 flight_time         # actual flight time of the leg [s]
float64 expected_time       # expected time of the leg from the route [s]
float64 remaining_time      # remaining mission budget at the decision [s]
string reason               # human-readable cause
