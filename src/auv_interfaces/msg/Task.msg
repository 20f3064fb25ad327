# A task carried by one directed edge of the waypoint graph (paper eq. 4).
uint32 edge_id        # id of the edge (GeoJSON MultiLineString feature id) that carries the task
uint32 start_id       # id of the edge's start node
uint32 end_id         # id of the edge's end node
float64 priority      # task priority rho [dimensionless, >= 0]
float64 duration      # task completion time delta [s, >= 0], spent on the edge on top of transit
