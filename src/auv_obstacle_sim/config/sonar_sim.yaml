# sonar_sim: ground-truth obstacle world + simulated forward-looking sonar (ROS time = sim time).
/**/sonar_sim:
  ros__parameters:
    use_sim_time: true                    # [bool] follow /clock from vehicle_sim
    scenario_file: ""                     # [path] scenario JSON; empty = place obstacles per route leg
    seed: 0                               # [-] random seed, [0, 2^31-1]
    obstacles_per_leg: 5                  # [-] obstacles placed on each new route leg (eq. 13); the least count when obstacles_per_leg_max is set, [0, 200]
    obstacles_per_leg_max: -1             # [-] most obstacles on a leg (count uniform in [obstacles_per_leg, this]); -1 = exactly obstacles_per_leg, [-1, 200]
    leg_probability: 1.0                  # [-] probability that a new route leg gets obstacles at all, [0, 1]
    scenario_kind: moving                 # [static|moving|current, or a comma list: each leg draws one] obstacle scenario per leg
    vehicle_speed: 3.0                    # [m/s] speed used for the placement passing times, [0.01, 50]
    world_step: 1.0                       # [s] ground-truth integration step, [0.01, 60]
    current_variation_amplitude: 0.0      # [m/s] spatial current variation amplitude, [0, 5]
    current_variation_wavelength: 2000.0  # [m] spatial current variation wavelength, [1, 1e6]
    max_range: 150.0                      # [m] maximum range, [1, 2000]
    min_range: 1.0                        # [m] blanking distance, [0, 100]
    horizontal_fov: 2.2689280275926285    # [rad] full horizontal FOV (130 deg; 6.283 = 360 deg), [0.01, 2pi]
    vertical_fov: 0.3490658503988659      # [rad] full vertical FOV (20 deg), [0.01, pi]
    ping_rate: 1.0                        # [Hz sim time] pings per simulated second, [0.01, 100]
    range_sigma0: 0.1                     # [m] range noise at zero range, [1e-6, 100]
    range_sigma_per_m: 0.005              # [m/m] range noise growth with range, [0, 1]
    bearing_sigma0: 0.008726646259971648  # [rad] bearing noise at zero range (0.5 deg), [1e-6, 1]
    bearing_sigma_per_m: 0.00017453292519943296   # [rad/m] bearing noise growth (1 deg/100 m), [0, 0.1]
    elevation_sigma0: 0.008726646259971648        # [rad] elevation noise at zero range (0.5 deg), [1e-6, 1]
    elevation_sigma_per_m: 0.00017453292519943296 # [rad/m] elevation noise growth (1 deg/100 m), [0, 0.1]
    p_detect_near: 0.98                   # [-] detection probability at zero range, [0, 1]
    p_detect_far: 0.7                     # [-] detection probability at max range, [0, 1]
    clutter_rate: 0.2                     # [1/ping] mean Poisson false alarms per ping, [0, 1000]
    clutter_radius_mean: 2.0              # [m] mean false-alarm radius, [0, 100]
    radius_sigma0: 0.5                    # [m] radius estimate noise at zero range, [0, 100]
    radius_sigma_per_m: 0.005             # [m/m] radius estimate noise growth, [0, 1]
    max_pings_per_cycle: 50               # [-] most pings generated per callback when the clock jumps, [1, 10000]
    max_odom_age: 60.0                    # [s] no pings with older odometry, [0, 1e6]
    history_window: 600.0                 # [s] ground-truth history kept behind now; 0 = all (bounded memory), [0, 1e9]
    retire_after: 43200.0                 # [s] per-leg obstacles placed longer ago are removed; 0 = never, [0, 1e9]
    publish_ground_truth: true            # [bool] publish sonar/ground_truth (tests/evaluation only)
    publish_known: true                   # [bool] publish the STATIC_KNOWN obstacles on obstacles/known (the chart the path planner plans around)
    frame_id: sonar                       # [frame] sonar frame of the contacts (FLU at base_link)
    world_frame_id: map                   # [frame] world frame (NED); must be obstacle_estimator's world_frame_id (it drops pings in another frame)
