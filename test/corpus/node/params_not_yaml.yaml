inssim_node: [1
