inssim_node:
  ros__parameters:
    start_time: 1e999
