imu: {rate_hz: 100}
trajectory: {file: does_not_exist.csv}
