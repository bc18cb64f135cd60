inssim_node:
  ros__parameters:
    seed: 3
