scenario: drive.yaml
matrix: {imu.grade: []}
