scenario: drive.yaml
seeds: 0
