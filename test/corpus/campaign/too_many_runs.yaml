scenario: drive.yaml
seeds: 600000
matrix: {imu.grade: [pos830, stim300]}
