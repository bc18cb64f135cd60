imu: {rate_hz: 100, vibration_mode: kinematic, gyro: {vibration: [{axis: x, amplitude_dps: 1, frequency_hz: 10}]}}
trajectory: {file: t.csv}
