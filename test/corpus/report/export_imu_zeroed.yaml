base: export
replace: {file: imu.csv, bytes: 4096}
