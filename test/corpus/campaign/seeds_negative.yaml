scenario: drive.yaml
seeds: [1, -2]
