base: export
write: {file: gnss.csv, text: "t_s,lat\n0.2,30\n"}
