inssim_node:
  ros__parameters:
    seed: [1, 2]
