arm_id: sim-arm-1
description: 'true geometry of the simulated arm: nominal + manufacturing errors'
session:
  bag: measurement.mcap
  start_ns: 1767225600000000000
  duration_s: 57.342247272858074
  messages: 28698
  joint_messages: 28672
  still_readings: 24
  outlier_stamps_ns:
  - 1767225609388289000
  moving_stamps_ns:
  - 1767225627468268000
simulation:
  seed: 103
  geometry_seed: 1
  poses: 25
  rate_hz: 500.0
  counts_per_rev: 4194304
  encoder_noise_rad: 2e-6
  tracker_noise_m: 0.000015
  outlier_probability: 0.03
  outlier_size_m:
  - 0.0005
  - 0.003
  moving_reading_probability: 0.05
  move_duration_s:
  - 0.8
  - 1.6
  still_duration_s: 1.0
  tremor_rad: 2e-6
  length_error_m: 0.001
  angle_error_rad: 0.008726646259971648
  frame: base_link
  joint_topic: /joint_states
  reference_topic: /reference_point
  nominal: bags/nominal.yaml
parameters:
  d0: 0.0005864937582317755
  d1: 0.05901439929330788
  d2: 0.04905274729435091
  d3: 0.04097261043935916
  r0: 0.029175140290521744
  r1: 0.04512838837095432
  r2: 0.034100780430416394
  r3: 0.025558858838501657
  s0: -0.0005189259602015201
  s1: 0.04052849455445028
  s2: 0.03992126508824609
  s3: 0.024936789630572734
  a0: 0.19941832295741826
  a1: 0.5998234174435668
  a2: 0.549080745321109
  a3: 0.15021477609926084
  theta_offset0: 0.003896332215815233
  theta_offset1: 0.006408461897445242
  theta_offset2: -0.002943756177277903
  theta_offset3: 0.0019609244847575533
  alpha_offset0: -0.0024294963129707376
  alpha_offset1: -0.004405350413518299
  alpha_offset2: -0.0002733896446850667
  alpha_offset3: -0.002349006869360002
