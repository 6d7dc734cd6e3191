rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    clock: lockstep
    controller: asmc
    description: takeoff, Y sine 1 mm amplitude (2 mm peak-to-peak) at 0.25 Hz, 
      3 periods at full amplitude between 4 s fades (paper sec. 5.2, Fig. 7); 
      controller asmc
    duration_s: '1'
    experiment: y_sine
    git_commit: ac25aaf
    golden_kept_topics: 
      /positioner/sensors,/positioner/setpoint,/positioner/state,/positioner/coil_currents,/positioner/controller/status
    golden_name: y_sine_1s
    golden_order: header stamp, setpoint before sensors at equal stamps
    overrides: '{}'
    params_controller: '{"controller": {"ros__parameters": {"controller": "asmc",
      "dt_s": 0.001}}}'
    params_driver: '{"driver": {"ros__parameters": {"backend": "sim", "rate_hz": 1000.0,
      "calibration_file": "", "autostart": false, "arm_when_steady_s": 0.0, "watchdog_periods":
      20, "true_state_decimation": 1}}}'
    params_loop: '{"loop": {"ros__parameters": {"stage": "sim", "wait_for_topics":
      [""], "wait_for_subscribers_s": 60.0, "diagnostics_period_s": 1.0}}}'
    params_player: '{"player": {"ros__parameters": {"mode": "lockstep", "topics":
      ["/positioner/sensors"], "lockstep_topic": "/positioner/sensors", "answer_topic":
      "/positioner/coil_currents", "answer_timeout_s": 1.0, "wait_for_subscribers":
      1, "wait_timeout_s": 20.0, "start_file": ""}}}'
    params_pose_estimator: '{"pose_estimator": {"ros__parameters": {"use_sim_time":
      false}}}'
    params_recorder: '{"recorder": {"ros__parameters": {"topics": ["/positioner/sensors",
      "/positioner/state", "/positioner/setpoint", "/positioner/coil_currents", "/positioner/controller/status",
      "/positioner/sim/true_state", "/positioner/driver/status", "/diagnostics"],
      "compression": "none", "discovery_period_s": 0.1, "flush_period_s": 0.25}}}'
    params_sim: '{"sim": {"ros__parameters": {"clock_mode": "lockstep", "rate_hz":
      1000.0, "seed": 0}}}'
    params_trajectory: '{"trajectory": {"ros__parameters": {"rate_hz": 1000.0, "on_finish":
      "hold", "start_delay_s": 0.0}}}'
    record_command: 'python tests/golden/record.py y_sine_1s  # runs: positioner run
      y_sine --duration 1.0 --seed 7 --controller asmc --topology composed --clock
      lockstep'
    seed: '7'
    stage: sim
    topics: 
      /positioner/sensors,/positioner/state,/positioner/setpoint,/positioner/coil_currents,/positioner/controller/status,/positioner/sim/true_state,/positioner/driver/status,/diagnostics
    topology: composed
    trajectory: '{"preset": "y_sine"}'
    trajectory_duration_s: '24'
  duration:
    nanoseconds: 5210561442
  files:
  - duration:
      nanoseconds: 5210561442
    message_count: 6506
    path: y_sine_1s.mcap
    starting_time:
      nanoseconds_since_epoch: 1797589575023497500
  message_count: 6506
  relative_file_paths:
  - y_sine_1s.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1797589575023497500
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 1301
    topic_metadata:
      name: /positioner/sensors
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: positioner_msgs/msg/SensorReadings
      type_description_hash: 
        RIHS01_9e9cec57eac5ad069622db9772e72b1d32ddba39ea6760c50592471fd9b2e609
  - message_count: 1302
    topic_metadata:
      name: /positioner/setpoint
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: transient_local
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: positioner_msgs/msg/Setpoint
      type_description_hash: 
        RIHS01_a6dd572c526de5b081ca50fbe4416ba11c1261562547f4ae06b50d7d0a28eb97
  - message_count: 1301
    topic_metadata:
      name: /positioner/state
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: positioner_msgs/msg/PlatenState
      type_description_hash: 
        RIHS01_82b38acffbfd11d582747a921bbb49b180f2d4c72d3009d87d1b86595a4021cd
  - message_count: 1301
    topic_metadata:
      name: /positioner/coil_currents
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: positioner_msgs/msg/CoilCurrents
      type_description_hash: 
        RIHS01_666952194257fa7c9bd26445852478faf0db864671f0c36e6cc1333f5ea95dc2
  - message_count: 1301
    topic_metadata:
      name: /positioner/controller/status
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: positioner_msgs/msg/ControllerStatus
      type_description_hash: 
        RIHS01_a735fba3e456f727d9ea0e35d0c8f038f45ea7c67e6850fb2f23c745867ac01f
  version: 9
