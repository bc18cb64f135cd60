base: bag
write: {file: metadata.yaml, text: '- 1'}
