imu: {rate_hz: 100}
trajectory: {file: /dev/zero, format: csv}
