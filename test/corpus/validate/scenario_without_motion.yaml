imu: {rate_hz: 100}
gnss: {}
