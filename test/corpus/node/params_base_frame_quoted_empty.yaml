inssim_node:
  ros__parameters:
    base_frame: ''
