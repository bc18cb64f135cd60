scenario: drive.yaml
matrix: {motion.9.uniform: [1]}
