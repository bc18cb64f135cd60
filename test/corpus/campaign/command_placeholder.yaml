scenario: drive.yaml
filter: {command: 'kf {config} {estimate}'}
