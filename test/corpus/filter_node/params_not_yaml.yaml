inssim_filter_node: [1
