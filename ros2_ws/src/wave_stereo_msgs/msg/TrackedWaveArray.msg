# The tracked waves at one image capture time, or predicted to a time between two captures.
# header.stamp: capture time of the latest image used (predicted: the time the tracks are
# predicted to, always before the next image's capture time unless that image came more than
# half a frame interval late); header.frame_id: base_link.

# reference values: how the boat's own motion is removed from the wave ranges
uint8 REFERENCE_NONE=0        # raw camera geometry, boat pitch and heave not removed
uint8 REFERENCE_HORIZON=1     # ranges measured against the detected sea horizon
uint8 REFERENCE_IMU=2         # ranges compensated with the IMU attitude

std_msgs/Header header
uint8 reference               # one of REFERENCE_*
TrackedWave[] tracks
bool has_next_impact          # true if some confirmed track is approaching (and still ahead, range > 0)
uint32 next_impact_id         # id of the confirmed approaching track with the smallest time_to_impact
float32 next_time_to_impact   # s, its time_to_impact (+inf if has_next_impact is false)
float32 next_time_to_impact_std  # s, its standard deviation
bool predicted                # true: no new image since the last message; the latest image's
                              # tracks predicted (constant velocity) to header.stamp, so that a
                              # camera slower than the tracker's min_publish_rate_hz still gives
                              # tracks at that rate (a staleness watchdog should use the newest
                              # message with predicted false)
