scenario: drive.yaml
matrix: {imu.grade: stim300}
