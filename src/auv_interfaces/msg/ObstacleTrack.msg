# One Kalman-filtered obstacle track, in the frame of the enclosing ObstacleTracks header.
uint8 KIND_UNKNOWN=0
uint8 KIND_STATIC_KNOWN=1
uint8 KIND_STATIC_UNCERTAIN=2
uint8 KIND_MOVING=3
uint8 KIND_DRIFTING=4
uint32 track_id                         # unique while the track lives; not reused while the estimator runs (a restarted one counts from 1 again)
uint8 kind                              # KIND_* (UNKNOWN when the estimator cannot tell)
geometry_msgs/Point position            # estimated centre [m] at the header stamp
geometry_msgs/Vector3 velocity          # estimated velocity [m/s]
float64 radius                          # smoothed radius estimate [m]
float64 radius_sigma                    # 1-sigma of the radius estimate [m]
float64[36] covariance                  # 6x6 row-major covariance of [x y z vx vy vz] [m^2, m^2/s, m^2/s^2]
float64 process_noise                   # white-acceleration spectral density q_a the filter used to predict this track [m^2/s^3]
float64 position_diffusion              # position random-walk rate d the filter used (eq. 11, d = q^2, adds d*dt to the position variance) [m^2/s]
                                        # NaN = unknown; both 0 = not filled by the producer (or a static track): consumers fall back to their own per-kind defaults
float64 age                             # time since the track was created [s]
uint32 hits                             # associated detections so far
uint32 misses                           # consecutive pings without an associated detection
bool confirmed                          # true after M-of-N confirmation
