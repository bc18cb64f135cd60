scenario: drive.yaml
seed: 0.5
