scenario: drive.yaml
filter: {command: 'kf "{imu} {estimate}'}
