# obstacle_estimator: Kalman multi-target tracker.
/**/obstacle_estimator:
  ros__parameters:
    use_sim_time: false             # [bool] false on a vehicle; true in simulation (follow /clock from vehicle_sim; mission_sim, the launch files and docker/compose.yaml set it)
    process_noise: 0.0001           # [m^2/s^3] default white-acceleration density q_a, [1e-12, 100]
    position_diffusion: 0.09        # [m^2/s] default random-walk position diffusion (eq. 11 q^2), [0, 100]
    default_kind: unknown           # [unknown|static_known|static_uncertain|moving|drifting] kind of new tracks (selects the noise)
    gate_probability: 0.99999       # [-] chi-square (3 dof) gate probability (d2 < 25.9), [0.5, 0.999999]
    confirm_m: 3                    # [-] M of the M-of-N confirmation, [1, 100]
    confirm_n: 5                    # [-] N of the M-of-N confirmation, [1, 100]
    delete_misses: 8                # [-] consecutive in-coverage misses deleting a confirmed track, [1, 10000]
    max_coast_time: 120.0           # [s] delete a track without update for this long, [0.1, 1e6]
    max_position_sigma: 60.0        # [m] delete a track whose position 1-sigma exceeds this, [0.1, 1e5]
    init_velocity_sigma: 0.6        # [m/s] 1-sigma of the unknown initial velocity, [0.01, 100]
    radius_process_noise: 0.05      # [m^2/s] random-walk density of the radius filter, [0, 100]
    radius_spread_gain: 0.05        # [-] EMA gain of the radius-variation estimate, [0, 1]
    future_tolerance: 10.0          # [s] pings stamped later than max(now, last accepted stamp) + this are dropped, [0, 1e6]
    max_ping_age: 600.0             # [s] pings stamped earlier than now - this are dropped (stale: the sonar on another clock), [0.1, 1e9]
    max_contact_range: 10000.0      # [m] contacts beyond this range are dropped, [1, 1e6]
    max_contacts_per_ping: 500      # [-] pings with more contacts are dropped (oversized; 500 cost 0.2 s a ping here, 2000 2-4 s), [1, 1e6]
    max_tracks: 5000                # [-] no new tracks beyond this, [1, 1e6]
    publish_tentative: false        # [bool] also publish unconfirmed tracks on obstacles/tracks
    max_tracks_rate: 0.0            # [Hz wall] maximum obstacles/tracks rate; 0 = one message per ping, [0, 1000]; at least one a wall second
    marker_rate: 2.0                # [Hz wall] maximum MarkerArray rate, [0, 100]
    world_frame_id: map             # [frame] frame of the published tracks (NED); pings whose world_frame_id differs are dropped
