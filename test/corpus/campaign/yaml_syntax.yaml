scenario: drive.yaml
matrix: {imu.grade: [pos830
