scenario: drive.yaml
matrix: {error: [1]}
