scenario: drive.yaml
matrix: {gnss.lever_arm_m: [[.inf, 0, 0]]}
