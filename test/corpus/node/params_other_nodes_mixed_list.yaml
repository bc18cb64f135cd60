ekf_filter_node:
  ros__parameters:
    imu0_config: [true, 1]
inssim_node:
  ros__parameters:
    seed: 3
