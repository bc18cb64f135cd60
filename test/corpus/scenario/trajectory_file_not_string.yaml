imu: {rate_hz: 100}
trajectory: {file: 12}
