scenario: drive.yaml
filter: {command: '  '}
