inssim_node:
  seed: 3
