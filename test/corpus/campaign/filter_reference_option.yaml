scenario: drive.yaml
filter: {reference: {gain: 2}}
