"""Pure-numpy simulation core (no ROS imports): Earth model, attitude, mechanization, motion, truth."""
