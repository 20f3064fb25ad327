# The estimator's current tracks. header.stamp: time the states refer to; header.frame_id: world frame.
std_msgs/Header header
ObstacleTrack[] tracks
uint64 pings_processed                  # sonar pings used so far
uint64 contacts_dropped                 # contacts rejected as malformed (NaN, negative range, ...) so far
uint64 pings_dropped                    # pings rejected (out-of-order, future or stale stamp, oversized, duplicate, malformed, another frame) so far
