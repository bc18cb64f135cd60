inssim_node:
  ros__parameters:
    gnss_fix_topic: '9fix'
