scenario: drive.yaml
seeds: 15000
matrix: {imu.grade: [pos830, stim300]}
