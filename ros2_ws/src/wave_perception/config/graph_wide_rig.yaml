# The wave-sensing graph for the 1.1 m wide-baseline rig 2 m above the water. Same nodes as
# graph.yaml; only what the rig changes is overridden:
# - disparity_range 128: a 1.1 m baseline sees the water 5 m ahead at ~97 px of disparity (64 is
#   the 12 cm rig's range);
# - camera_height 2.0 m;
# - tracker range_std_fraction 0.04: this rig's far lines move less than 5 % of range between
#   frames (measured: docs/waves.md#wide-rig-measurement-noise).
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
