base: gins
write: {file: imu.txt, text: "259218.02 0 0 0 0 0 -0.196\n259218.06 0 0 0 0 0 -0.196\n"}
