# Defaults of the disparity node (wave_perception/stereo/disparity_node.py; descriptions in
# wave_perception/stereo/matcher.py StereoParams). Tuned for 640x360 low-angle sea scenes.
disparity:
  ros__parameters:
    matcher: "sgbm"
    sgbm_mode: "3way"
    min_disparity: 0
    disparity_range: 64
    correlation_window_size: 5
    downscale: 1
    sync_tolerance: 0.0       # s, exact stamp pairing (simulator, hardware-synced rigs)
    sync_queue_size: 5
    publish_points: false
