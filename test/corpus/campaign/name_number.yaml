scenario: drive.yaml
name: 12
