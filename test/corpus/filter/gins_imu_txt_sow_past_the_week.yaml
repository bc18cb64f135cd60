base: gins
write: {file: imu.txt, text: "700000 0 0 0 0 0 0\n"}
