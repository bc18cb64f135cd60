inssim_node:
  ros__parameters:
    loop: 1
