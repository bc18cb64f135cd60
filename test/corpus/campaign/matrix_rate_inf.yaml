scenario: drive.yaml
matrix: {imu.rate_hz: [100, .inf]}
