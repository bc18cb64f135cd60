scenario: drive.yaml
filter: {command: 'kf {estimate}', timeout_s: -1}
