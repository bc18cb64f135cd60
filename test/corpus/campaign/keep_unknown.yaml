scenario: drive.yaml
keep: [plots]
