scenario: drive.yaml
matrix: {imu.rate_hz: [.nan]}
