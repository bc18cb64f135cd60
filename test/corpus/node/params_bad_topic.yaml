inssim_node:
  ros__parameters:
    imu_topic: 'bad topic!'
