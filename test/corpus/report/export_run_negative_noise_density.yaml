base: export
write: {file: run.yaml, text: "imu_rate_hz: 50.0\ngyro: {white_noise_density_si: [-1, 0, 0], bias_random_walk_si: [0, 0, 0], bias_gm_sigma_si: [0, 0, 0], bias_gm_correlation_time_s: [.inf, .inf, .inf], quantization_si: 0}\n"}
