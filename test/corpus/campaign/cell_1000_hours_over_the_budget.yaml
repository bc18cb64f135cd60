scenario: drive.yaml
matrix: {motion.0.1: [3600000]}   # 1000 h
