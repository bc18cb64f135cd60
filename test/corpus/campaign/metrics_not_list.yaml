scenario: drive.yaml
metrics: all.horizontal_rms_m
