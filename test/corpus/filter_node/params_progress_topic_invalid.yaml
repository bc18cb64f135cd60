inssim_filter_node:
  ros__parameters:
    progress_topic: filter progress
