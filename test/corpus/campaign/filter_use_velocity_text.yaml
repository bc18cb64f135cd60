scenario: drive.yaml
filter: {reference: {use_velocity: maybe}}
