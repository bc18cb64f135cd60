base: export
append: {file: imu.csv, text: "30.02,0,0,0,0,0,0\n"}
