scenario: drive.yaml
matrix: {seed: [1, 2]}
