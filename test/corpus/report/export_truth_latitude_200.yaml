base: export
append: {file: truth.csv, text: "30.02,200,114.3,20,0,0,0,0,0,0\n"}
