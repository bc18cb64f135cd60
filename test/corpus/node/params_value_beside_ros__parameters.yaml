inssim_node:
  ros__parameters:
    seed: 3
  other: 1
