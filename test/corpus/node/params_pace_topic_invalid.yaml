inssim_node:
  ros__parameters:
    pace_topic: 'progress!'
