scenario: drive.yaml
filter: {command: 'kf {imu}', estimate_file: /tmp/x.nav}
