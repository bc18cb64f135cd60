inssim_filter_node:
  ros__parameters:
    nhc_sigma: 0.1
