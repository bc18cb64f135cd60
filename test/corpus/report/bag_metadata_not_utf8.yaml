base: bag
write: {file: metadata.yaml, hex: fffe0041}
