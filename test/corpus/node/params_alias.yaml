inssim_node:
  ros__parameters:
    seed: &s 3
    ack_window: *s
