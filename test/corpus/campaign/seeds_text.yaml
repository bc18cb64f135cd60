scenario: drive.yaml
seeds: three
