scenario: drive.yaml
matrix: {imu.grade: [stim300], motion.0.1: [20, 360000]}   # 100 h
