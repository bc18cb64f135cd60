inssim_node: {}
