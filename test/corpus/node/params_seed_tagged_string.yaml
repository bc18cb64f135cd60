inssim_node:
  ros__parameters:
    seed: !!str 5
