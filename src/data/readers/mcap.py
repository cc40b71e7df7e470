"""Reader of an MCAP bag (a ``.mcap`` file, a ROS 2 bag folder with MCAP storage, or a folder
holding one)."""

from src.data.readers.bag import bag_reader

READER = bag_reader("mcap", "an MCAP bag (a .mcap file, or metadata.yaml + .mcap)")
