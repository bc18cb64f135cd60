base: export
append: {file: imu.csv, text: "1,2,3\n"}
