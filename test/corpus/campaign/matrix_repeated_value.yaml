scenario: drive.yaml
matrix: {imu.grade: [stim300, stim300]}
