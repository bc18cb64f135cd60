inssim_node:
  ros__parameters:
    truth_rate_hz: 7.0
