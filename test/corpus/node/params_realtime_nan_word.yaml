inssim_node:
  ros__parameters:
    realtime_factor: nan
