"""Non-ROS outputs: text files for filters that do not read ROS bags."""
