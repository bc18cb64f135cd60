base: export
append: {file: gnss.csv, text: "30.2,30.5,114.3,20,0,0,0,0.3,0.3,0.3,0.5,0.5,0.5,7,1\n"}
