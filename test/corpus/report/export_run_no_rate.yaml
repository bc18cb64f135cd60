base: export
write: {file: run.yaml, text: 'seed: 1'}
