inssim_node:
  ros__parameters:
    qos_depth: 0
