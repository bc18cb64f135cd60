inssim_node:
  ros__parameters:
    sed: 3
