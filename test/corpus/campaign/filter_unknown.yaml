scenario: drive.yaml
filter: kalman
