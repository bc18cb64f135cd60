base: export
append: {file: truth.csv, text: "30.0,30.5,114.3,20,0,0,0,0,0,0\n"}
