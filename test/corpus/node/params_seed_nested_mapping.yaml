inssim_node:
  ros__parameters:
    seed:
      value: 3
