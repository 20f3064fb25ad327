# One sonar detection, polar in the sonar frame of the enclosing SonarContacts header
# (x forward, y left, z up; bearing counter-clockwise from x, elevation up from the x-y plane).
float64 range              # slant range to the contact centre [m], > 0
float64 bearing            # azimuth [rad], in [-pi, pi]
float64 elevation          # elevation [rad], in [-pi/2, pi/2]
float64 radius             # estimated radius of the contact [m], >= 0
float64 range_sigma        # 1-sigma range noise of this detection [m]
float64 bearing_sigma      # 1-sigma bearing noise [rad]
float64 elevation_sigma    # 1-sigma elevation noise [rad]
float64 radius_sigma       # 1-sigma radius noise [m]
float64 intensity          # echo strength [dimensionless, 0..1]
