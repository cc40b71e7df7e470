"""ROS 1 / ROS 2 / MCAP bags read as recordings to correct (``reader``, through rosbags)."""
