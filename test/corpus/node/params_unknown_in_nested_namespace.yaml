/**:
  inssim_node:
    ros__parameters:
      sede: 1
