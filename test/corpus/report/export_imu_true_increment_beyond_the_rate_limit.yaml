# 100 rad in a 50 Hz interval: 5000 rad/s, beyond the angular-rate limit of 2000 rad/s
base: export
append: {file: imu_true.csv, text: "30.02,100,0,0,0,0,0\n"}
