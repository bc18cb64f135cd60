scenario: drive.yaml
metrics: [rms]
