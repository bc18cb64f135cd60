base: export
write: {file: truth.csv, hex: "fffe0000"}
