# Simulator truth: one crest of the simulated surface as the left camera sees it.
# Image coordinates: px in the rectified left image (origin top-left pixel centre, u right, v down).
# Sea-plane quantities in base_link (REP-103: x forward, y left, z up) on the mean water plane.

int32 wave_id                 # id of the TruthWave this crest belongs to (-1: not on the boat's track)
float32 u1                    # px, first endpoint, column
float32 v1                    # px, first endpoint, row
float32 u2                    # px, second endpoint, column
float32 v2                    # px, second endpoint, row
float32 range                 # m, horizontal distance from the left optical centre to the crest midpoint
float32 bearing               # rad, direction of the midpoint, 0 = ahead, positive to port
float32 crest_elevation       # m, crest above mean water
float32 height                # m, prominence: crest minus the higher of the troughs on either side along the line of sight
float32 length                # m, crest length on the sea plane
float32 shadow_length         # m, water behind the crest hidden from the left camera (along the line of sight)
float32 shadow_length_other   # m, the same for the other (right or lower) camera
uint32 occluded_px            # px, occlusion-mask pixels in the band just beyond the crest
bool hides_water              # true if the crest hides water from the other camera (an occlusion hole)
