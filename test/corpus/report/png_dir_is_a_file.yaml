base: export
png_dir: file
