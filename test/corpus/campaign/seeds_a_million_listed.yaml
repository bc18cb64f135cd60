scenario: drive.yaml
seeds: 1000000
