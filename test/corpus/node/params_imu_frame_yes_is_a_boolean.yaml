inssim_node:
  ros__parameters:
    imu_frame: yes
