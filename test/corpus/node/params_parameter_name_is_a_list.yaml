inssim_node:
  ros__parameters:
    ? [a, b]
    : 1
