"""Reader of a ROS 1 ``.bag`` (a file starting ``#ROSBAG V2.0``, or a folder holding one)."""

from src.data.readers.bag import bag_reader

READER = bag_reader("rosbag1", "a ROS 1 bag (a file starting #ROSBAG V2.0)")
