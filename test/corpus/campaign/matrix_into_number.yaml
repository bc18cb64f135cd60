scenario: drive.yaml
matrix: {seed.x: [1]}
