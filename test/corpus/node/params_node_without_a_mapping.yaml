inssim_node: 3
