inssim_node:
  ros__parameters:
    map_frame: /map
