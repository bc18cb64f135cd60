inssim_node:
  ros__parameters: 3
