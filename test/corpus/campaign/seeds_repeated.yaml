scenario: drive.yaml
seeds: [4, 4]
