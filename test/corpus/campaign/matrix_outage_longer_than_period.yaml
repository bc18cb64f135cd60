scenario: drive.yaml
matrix: {gnss.outage_pattern: [{period_s: 10, duration_s: 20}]}
