base: export
append: {file: truth.csv, text: "99,nan,114,20,0,0,0,0,0,0\n"}
