inssim_filter_node:
  ros__parameters:
    ? [nhc_std_mps]
    : 0.1
