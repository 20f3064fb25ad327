# A route through the waypoint graph from a start node to a target node, no node or edge twice.
# Positions are in the graph's frame (header.frame_id, default "map", NED: x north, y east,
# z down = depth), in metres.
std_msgs/Header header
uint32 route_id                    # route_planner: increments with every route it returns (0 = none);
                                   # mission_manager: the mission's route number (Table 2 B), from 1 each mission
uint32[] node_ids                  # visited node ids, start first, target last
uint32[] edge_ids                  # traversed edge ids; len(edge_ids) == len(node_ids) - 1
geometry_msgs/Point[] points       # node positions [m], one per node id
float64[] leg_times                # expected time of each edge [s]: d / v + task duration (or override),
                                   # without the duration when the route does not do the edge's task
Task[] tasks                       # tasks the route does, in route order (all tasks on its edges
                                   # unless the request made tasks optional)
float64 route_time                 # sum of leg_times [s]
float64 priority                   # sum of task priorities collected [dimensionless]
float64 available_time             # budget the route was planned against [s]
bool valid                         # true when the route is feasible: route_time <= available_time
