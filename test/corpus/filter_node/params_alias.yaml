inssim_filter_node:
  ros__parameters:
    qos_depth: &d 10
    wait_for_subscribers: *d
