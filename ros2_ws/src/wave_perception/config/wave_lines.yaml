# Defaults of the wave line detector (wave_perception/waves/wave_lines_node.py; the detector's
# parameters are documented in wave_perception/waves/lines.py WaveLineParams).
wave_lines:
  ros__parameters:
    source: "disparity"          # or "confidence" / "rgb" (seed 001 Fig. 13 comparison)
    camera_height: 0.0           # m, left camera above mean water; 0 = estimated from the sea plane
    nominal_pitch_deg: -8.0      # deg, camera pitch on a calm sea (positive = looking up)
    reference: "auto"            # horizon if fresh, else IMU, else nominal attitude
    horizon_max_age: 0.15        # s
    direction_tol_deg: 15.0
    hough_mode: "probabilistic"
