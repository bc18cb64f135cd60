scenario: drive.yaml
filter: {reference: {}, command: x}
