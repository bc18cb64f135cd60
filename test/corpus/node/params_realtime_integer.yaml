inssim_node:
  ros__parameters:
    realtime_factor: 2
