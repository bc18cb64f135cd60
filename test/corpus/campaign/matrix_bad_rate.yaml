scenario: drive.yaml
matrix: {gnss.rate_hz: [3]}
