scenarios: [drive.yaml, drive.yaml]
