# The paper's hardest vector-sum case, flown live: the static Eq. 2 field, 3 sensors each with
# N(0, 2) noise per reading. Three vehicles on the mock autopilot start 30-50 m from the source and
# fly the source-estimating controller: it fits Eq. 2 to every reading taken along its path
# (its own position comes from telemetry) and flies to the estimate. Compare with
# `controller: {kind: vector_sum}` on the same file.
name: estimator_demo
seed: 3
origin: {lat_deg: -35.363261, lon_deg: 149.165230, alt_amsl_m: 584.0}

plume:
  kind: sqrt_distance
  source_ne_m: [0.0, 0.0]
  alpha: 173.741
  beta: 55.0
  gamma: -288.49

sensors:
  kind: simulated
  geometry: {kind: ring, count: 3, radius_m: 0.1}
  noise_sigma: 2.0

controller:
  kind: source_estimator
  speed_mps: 2.0
  calibration: {alpha: 173.741, beta: 55.0, gamma: -288.49}
  approach_gain_per_s: 1.0
  arrive_m: 0.2

autopilot:
  kind: mock
  flavour: px4
  speedup: 10.0
  ekf_ready_s: 3.0

vehicles:
  - {name: alpha, sysid: 1, start_ne_m: [43.3, 25.0]}
  - {name: bravo, sysid: 2, start_ne_m: [-20.0, 35.0]}
  - {name: charlie, sysid: 3, start_ne_m: [-30.0, -10.0]}

flight:
  altitude_m: 5.0
  control_rate_hz: 10.0
  max_flight_time_s: 120.0

output:
  dir: runs
