# One wave crest found as a straight line in an image of the left (or top) camera.
# Image coordinates are pixels of the rectified left image, origin at the top-left pixel
# centre, u to the right, v down (the image's *_optical frame, REP-103).
# Sea-plane quantities are in the boat frame base_link (REP-103: x forward, y left, z up),
# projected on the mean water plane.

# size_class values: relative to the recent distribution of occlusion-hole areas
uint8 SIZE_UNKNOWN=0
uint8 SIZE_SMALL=1
uint8 SIZE_MEDIUM=2
uint8 SIZE_LARGE=3

# range_source values
uint8 RANGE_NONE=0
uint8 RANGE_FROM_DISPARITY=1   # triangulated from valid disparity along the line
uint8 RANGE_FROM_HORIZON=2     # range = h / tan(depression angle below the horizon)

float32 u1                 # px, first endpoint, column
float32 v1                 # px, first endpoint, row
float32 u2                 # px, second endpoint, column
float32 v2                 # px, second endpoint, row
float32 rho                # px, Hough normal distance of the line from the image origin
float32 theta              # rad, Hough normal angle from the image +u axis towards +v, in [0, pi)

float32 range              # m, horizontal distance from the camera to the line's midpoint on the sea plane
                           #   (from disparity: of the point the detector's disparity_read_px, 1 px, below it)
float32 range_std          # m, one standard deviation of range (NaN if unknown)
float32 bearing            # rad, direction of the line's midpoint in base_link, 0 = ahead, positive to port (left)
uint8 range_source         # one of RANGE_*

float32 occlusion_area     # px^2, area of the occlusion hole (invalid disparity) right behind the crest
uint8 size_class           # one of SIZE_*
float32 score              # dimensionless in [0, 1], detector confidence that this is a wave crest
float32 crest_height       # m, the crest above the lowest water in front of it (within the detector's
                           #   crest_height_window_m, 7 m by default, from the disparity); NaN if unknown.
                           #   A producer that does not estimate it must set NaN: 0 is a known flat crest.
float32 track_range        # m, along the heading from the camera to where the crest line, extended,
                           #   crosses the boat's track (the crest's impact distance); NaN if unknown or
                           #   the crest runs within 30 deg of the heading. Producers that do not compute
                           #   it must set NaN.
