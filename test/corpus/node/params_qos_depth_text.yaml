inssim_node:
  ros__parameters:
    qos_depth: deep
