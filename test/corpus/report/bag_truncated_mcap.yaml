base: bag
truncate: {file: inssim_0.mcap, bytes: 6000}
