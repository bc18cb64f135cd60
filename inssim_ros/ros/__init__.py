"""The ROS 2 edge: message conversion (NED/FRD to ENU/FLU), the live node, bag writing."""
