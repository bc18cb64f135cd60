scenario: drive.yaml
scenarios: [drive.yaml]
