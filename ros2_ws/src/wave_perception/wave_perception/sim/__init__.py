"""Sea and tank simulators with truth from physics: JONSWAP seas, the boat's response, stereo rigs,
the renderer, the IMU and a fake Pixhawk (``sea``, ``boat``, ``camera``, ``render``, ``imu``,
``pixhawk``), seed 000's wave tank (``tank``), and the bag writers (``sea_bag``, ``tank_bag``)."""
