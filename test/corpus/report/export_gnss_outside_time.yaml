base: export
append: {file: gnss.csv, text: "9999,30,114,20,0,0,0,1,1,1,1,1,1,1,2\n"}
