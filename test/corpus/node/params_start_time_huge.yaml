inssim_node:
  ros__parameters:
    start_time: 1.0e12
