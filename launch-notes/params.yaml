# ROS 2 parameter file for `armcmm node` (--params-file launch-notes/params.yaml).
# `/**` applies to every node; a section named after the node (or /ns/node) overrides it.
/**:
  ros__parameters:
    base_frame: base_link
    probe_frame: probe
    joint_names: [theta0, theta1, alpha1, theta2, alpha2, theta3]
    service_mapping: enhanced        # rmw_fastrtps (ROS 2 default); `cyclone` for rmw_cyclonedds
    diagnostics_period: 1.0          # s
    pairing:
      window: 0.05                   # s, half-width around a reference stamp
      speed_limit: 0.002             # rad/s, fastest joint motion still counted as still
/arm1/armcmm:
  ros__parameters:
    calibration_file: /var/lib/armcmm/arm1.yaml
/arm2/armcmm:
  ros__parameters:
    calibration_file: /var/lib/armcmm/arm2.yaml
    joint_names: [arm2_j0, arm2_j1, arm2_j2, arm2_j3, arm2_j4, arm2_j5]
