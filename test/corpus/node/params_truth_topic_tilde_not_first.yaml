inssim_node:
  ros__parameters:
    truth_topic: truth/~odom
