# Defaults of the MAVLink IMU node (horizon_imu/mavlink_imu_node.py declares and documents each).
mavlink_imu:
  ros__parameters:
    connection: "udpin:0.0.0.0:14550"   # or /dev/ttyACM0, udpout:HOST:PORT, tcp:HOST:PORT, file.tlog
    baud: 57600
    rate_hz: 50.0                      # ATTITUDE / HIGHRES_IMU rate asked for with SET_MESSAGE_INTERVAL
    frame_id: "base_link"
    orientation_stdev: 1.0             # rad, MAVROS default
    angular_velocity_stdev: 0.000349065850398866   # rad/s, MAVROS default (0.02 deg/s)
    linear_acceleration_stdev: 0.0003  # m/s^2, MAVROS default
    heartbeat_timeout_s: 5.0
    link_timeout_s: 3.0
    timesync_rate_hz: 1.0
