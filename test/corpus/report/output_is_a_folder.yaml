base: export
output: folder
