# vehicle_sim: kinematic AUV + simulation clock. Runs on WALL time (use_sim_time false).
/**/vehicle_sim:
  ros__parameters:
    use_sim_time: false              # [bool] must stay false: this node publishes /clock
    initial_position: [0.0, 0.0, 0.0]  # [m] NED start position (x north, y east, z depth)
    initial_yaw: 0.0                 # [rad] initial heading, [-pi, pi]
    speed: 3.0                       # [m/s] constant along-path speed, [0.01, 50]
    time_scale: 200.0                # [-] simulated seconds per wall second, [0.01, 10000]
    idle_time_scale: 1.0             # [-] ... while mission/status says planning, path_planner/busy, after a task's end, or the tracks or pings lag (max_sensing_lag), [0.01, 10000]
    busy_timeout: 10.0               # [s wall] a path_planner/busy true, a task end passed, or a late tracks message or ping, longer ago is ignored, [0.1, 3600]
    max_sensing_lag: 5.0             # [s sim] idle_time_scale while the last obstacles/tracks came stamped more than this behind the clock, or the last sonar/contacts ping is older (plus the ping period); 0 = never, [0, 3600]
    clock_rate: 100.0                # [Hz wall] /clock and odom ticks, [1, 1000]
    idle_clock_rate: 10.0            # [Hz wall] /clock and odom while at idle_time_scale (<= clock_rate), [1, 1000]
    start_time: 0.0                  # [s] simulated time at start, [0, 1e9]
    publish_clock: true              # [bool] publish /clock
    follow_times: false              # [bool] follow the path's pose stamps instead of the constant speed
    frame_id: map                    # [frame] odom frame (world, NED)
    child_frame_id: base_link        # [frame] vehicle body frame (FRD)
    odom_best_effort: false          # [bool] publish odom best effort (a SensorDataQoS navigation driver); the stack takes either
