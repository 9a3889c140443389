# One wave followed over time by a Kalman filter whose state is (range, closing speed).
# Ranges are horizontal distances on the mean water plane from the bow reference point,
# measured in a frame the boat's pitch and heave do not move (see TrackedWaveArray.reference).

uint32 id                     # stable track id, never reused within a run
bool confirmed                # true once the track had enough hits (tracker parameter)
float32 range                 # m, filtered horizontal distance to the crest
float32 range_std             # m, one standard deviation of range from the filter covariance
float32 closing_speed         # m/s, rate at which the range shrinks (positive = approaching)
float32 closing_speed_std     # m/s, one standard deviation of closing_speed
float32 time_to_impact        # s, range / closing_speed; +inf when the wave is not approaching
float32 time_to_impact_std    # s, one standard deviation of time_to_impact (first-order propagation)
float32 bearing               # rad, direction of the crest in base_link, 0 = ahead, positive to port
uint8 size_class              # WaveLine.SIZE_* of the latest associated line
float32 occlusion_area        # px^2, occlusion-hole area of the latest associated line
float32 height                # m, trough-to-crest height: median of the known crest_heights of its latest tracked lines; NaN if unknown
builtin_interfaces/Time first_seen   # capture time of the first line of this track
float32 age                   # s, time since first_seen
uint32 hits                   # number of frames with an associated line
uint32 misses                 # consecutive frames without one
