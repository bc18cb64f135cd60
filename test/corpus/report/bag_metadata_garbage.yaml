base: bag
write: {file: metadata.yaml, text: '[unclosed'}
