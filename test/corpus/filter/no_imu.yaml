base: export
delete: imu.csv
