base: bag
metadata_custom: {inssim_ros.run: "{imu_rate_hz: 50.0, start_time_unix_ns: 0, gnss_lever_arm_b_m: [1.0e300, 0, 0]}"}
