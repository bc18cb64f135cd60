# The smallest campaign: two IMU grades on the campaign drive, three seeds each, the reference filter.
#   inssim_campaign config/campaigns/grades.yaml -o out/grades
scenario: drive.yaml
matrix: {imu.grade: [pos830, stim300], gnss.grade: [high]}
seeds: 3
filter: reference
