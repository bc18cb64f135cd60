inssim_node:
  ros__parameters:
    gnss_velocity_frame: ned
