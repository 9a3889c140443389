# The wave-sensing graph for the 1.1 m wide-baseline rig 2 m above the water (the issue's long-range
# rig). Same nodes as graph.yaml; only what the rig changes is overridden:
# - disparity_range 128: a 1.1 m baseline sees the water 5 m ahead at ~97 px of disparity (64 is
#   the 12 cm rig's range);
# - camera_height 2.0 m;
# - tracker range_std_fraction 0.04: this rig's lines at 25-35 m come from 15-20 px of disparity
#   and move less than 5 % of range between frames. Four simulated 60 s scenes (seeds 11-14),
#   detector and tracker run offline on the graph's disparity with the corrected horizon (the one
#   before was 6 px high): median TTI error at 5 s 0.61 s (95 % interval 0.37-0.86 s, 30 waves,
#   coverage 0.52) against 0.76 s (0.46-1.10, 24 waves, 0.36) with the default 0.05; at
#   1 / 2 / 3 s 0.32 / 0.62 / 0.60 s against 0.29 / 0.51 / 0.49 s. Extrapolating the exact truth
#   range and speed (constant velocity) misses by 0.40 s at 5 s on the same scenes.
# ./wave run --bag BAG --graph <share>/config/graph_wide_rig.yaml, or
# ros2 launch wave_perception wave_graph.launch.py graph:=graph_wide_rig.yaml
nodes:
  - name: disparity
    package: wave_perception
    executable: disparity
    params_files: [config/disparity.yaml]
    parameters: {disparity_range: 128}
    outputs: [/stereo/disparity, /stereo/confidence]
  - name: horizon
    package: horizon_imu
    executable: horizon
    params_files: [config/horizon.yaml]
    outputs: [/horizon]
  - name: wave_lines
    package: wave_perception
    executable: wave_lines
    params_files: [config/wave_lines.yaml]
    parameters: {camera_height: 2.0}
    outputs: [/waves/lines]
  - name: wave_tracker
    package: wave_perception
    executable: wave_tracker
    params_files: [config/wave_tracker.yaml]
    parameters: {range_std_fraction: 0.04}
    outputs: [/waves/tracks]
