base: bag
replace: {file: inssim_0.mcap, bytes: 0}
