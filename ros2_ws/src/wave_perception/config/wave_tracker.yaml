# Defaults of the wave tracker (wave_perception/waves/wave_tracker_node.py; parameters documented in
# wave_perception/waves/tracker.py TrackerParams).
wave_tracker:
  ros__parameters:
    accel_psd: 2.0               # m^2/s^3
    confirm_hits: 3
    max_misses: 3
    gate_sigmas: 3.5
    min_line_height_m: 0.06      # m, lines of crests known to be lower are not tracked (0 = track all)
