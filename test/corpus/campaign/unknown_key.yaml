scenario: drive.yaml
runs: 5
