# Parameters of inssim_node (every one it accepts, at its default unless said otherwise).
#   inssim_node --ros-args --params-file config/inssim_node.yaml
# "/**" applies to the node whatever its name.
/**:
  ros__parameters:
    scenario: ""                  # scenario YAML file; "" = the packaged default (vehicle.yaml)
    seed: -1                      # -1 = the scenario's seed
    realtime_factor: 1.0          # simulated s per wall s; 0 = as fast as the subscribers take the data
    publish_clock: false          # /clock, published before the data it covers
    start_time: -1.0              # stamp of t = 0, s since 1970; negative = the wall clock at start
    truth_rate_hz: 0.0            # ground-truth odometry rate (divides the IMU rate); 0 = IMU rate
    publish_orientation: false    # true attitude in the Imu messages, topic imu/data
    wait_for_subscribers: 0       # start once this many subscriptions exist on the IMU topic
    loop: false                   # start the scenario again at its end
    qos_depth: 100                # reliable, keep last; QoS overrides: qos_overrides./imu/data_raw.publisher...
    ack_window: 5                 # realtime_factor 0: epochs per acknowledged window (<= half the subscribers' depth)
    pace_topic: ""                # realtime_factor 0: follow the consumer's progress (header stamps on this topic;
                                  #   /inssim/progress with inssim_ros.ros.api.report_progress)
    allow_other_publishers: false # start even if another node publishes on the sensor or truth topics
    imu_topic: ""                 # "" = imu/data_raw (imu/data with orientation)
    gnss_fix_topic: gnss/fix
    gnss_velocity_topic: gnss/vel
    gnss_velocity_frame: enu      # enu (ENU components, frame enu_frame) or body (antenna velocity in base_frame)
    gnss_heading_topic: gnss/heading  # with a gnss.heading block: Imu, orientation only, only with a fix
    odometer_topic: odom/wheel      # with an odometer block: Odometry (twist.linear.x of wheel_frame)
    barometer_topic: barometer/pressure   # with a barometer block: FluidPressure (Pa)
    magnetometer_topic: imu/mag     # with a magnetometer block: MagneticField (T, imu_frame)
    truth_topic: ground_truth/odom
    publish_tf: false             # the truth's map -> base_link on /tf (/tf_static is always published)
    tf_rate_hz: 0.0               # 0 = the truth rate
    imu_frame: imu_link
    gnss_frame: gnss_link
    map_frame: map
    base_frame: base_link
    enu_frame: enu
    odom_frame: odom              # the wheel odometer's frame id
    wheel_frame: wheel_link       # its child frame: the contact point (on /tf_static)
    heading_frame: gnss_heading_link   # the heading's frame: x along the baseline (on /tf_static)
