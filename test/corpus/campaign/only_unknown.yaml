scenario: drive.yaml
