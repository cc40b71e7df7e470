"""Reader of a ROS 2 bag with sqlite3 storage (a folder with ``metadata.yaml`` and a ``.db3``, a
``.db3`` file, or a folder holding one)."""

from src.data.readers.bag import bag_reader

READER = bag_reader("rosbag2", "a ROS 2 sqlite3 bag (metadata.yaml + .db3, or a .db3 file)")
