# Defaults of the tank nodes (wave_perception/tank/tank_markers_node.py, tank_sea_state_node.py).
tank_markers:
  ros__parameters:
    small_markers: "auto"    # small-marker settings below 1280 px wide
    still_frames: 30         # the recording starts with this many frames of still water
    max_gap: 5               # frames interpolated at most
    sat_min: 120
    val_min: 70
tank_sea_state:
  ros__parameters:
    period: 10.0             # s between publications
    min_duration: 20.0       # s of clean series before a sea state
    depth: 0.32              # m, water depth (Test C): also <marker>_eulerian sea states; 0 = none
