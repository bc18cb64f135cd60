/inssim_node:
  ros__parameters:
    realtime: 1.0
