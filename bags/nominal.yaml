# Nominal (design) geometry of the simulated 6-axis arm used by the shipped bags.
# Pair-unit model (armcmm::model docs); metres and radians; reach about 1.2 m from the shoulder.
arm_id: sim-arm-1
description: nominal design geometry of the simulated arm (no manufacturing errors)
parameters:
  d0: 0.0
  d1: 0.06
  d2: 0.05
  d3: 0.04
  r0: 0.03
  r1: 0.045
  r2: 0.035
  r3: 0.025
  s0: 0.0
  s1: 0.04
  s2: 0.04
  s3: 0.025
  a0: 0.2
  a1: 0.6
  a2: 0.55
  a3: 0.15
  theta_offset0: 0.0
  theta_offset1: 0.0
  theta_offset2: 0.0
  theta_offset3: 0.0
  alpha_offset0: 0.0
  alpha_offset1: 0.0
  alpha_offset2: 0.0
  alpha_offset3: 0.0
