# Simulator truth from the sea's physics at the bow, sampled at a fixed rate (>= 50 Hz), independent
# of the crest bookkeeping of TruthWaveArray: the water an impact is judged by.
# header.stamp: the sample's time (simulation time mapped onto ROS time); header.frame_id: world
# (x, y horizontal, z up, z = 0 the mean water level; the boat starts at the origin heading +x).
std_msgs/Header header
geometry_msgs/Point position  # m, the bow (the boat's centreline at the bow, at its rest waterline) in world
float32 elevation             # m, sea surface elevation under the bow above mean water
float32 heave                 # m, the boat's heave (base_link origin above its rest height)
float32 speed                 # m/s, the boat's speed over ground along its heading
