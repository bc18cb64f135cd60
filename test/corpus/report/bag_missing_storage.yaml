base: bag
delete: inssim_0.mcap
