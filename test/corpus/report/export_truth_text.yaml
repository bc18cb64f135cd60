base: export
write: {file: truth.csv, text: "t_s\nzero\n"}
