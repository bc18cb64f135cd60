base: export
write: {file: run.yaml, hex: ff00ff00}
