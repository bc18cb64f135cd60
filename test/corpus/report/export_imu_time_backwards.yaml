base: export
append: {file: imu.csv, text: "0.5,0,0,0,0,0,0\n"}
