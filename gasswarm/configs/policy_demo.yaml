# The shipped policy (gasswarm/policies/default.npz: PPO, numpy inference, no torch needed)
# flying two vehicles on the mock autopilot over the RL world's Eq. 2 field.
name: policy_demo
seed: 5
origin: {lat_deg: -35.363261, lon_deg: 149.165230, alt_amsl_m: 584.0}

plume:
  kind: sqrt_distance        # the RL world's fit: 1000 at the source, 100 at 50 m, valid to 100 m
  source_ne_m: [0.0, 0.0]
  alpha: 307.279
  beta: 100.0
  gamma: -2072.792

sensors:
  kind: simulated
  geometry: {kind: ring, count: 6, radius_m: 0.5}   # as trained: 6 sensors, sensor 0 forward
  noise_sigma: 2.0

controller:
  kind: policy
  path: null                 # null: the shipped policy
  speed_mps: 1.5
  calibration: {alpha: 307.279, beta: 100.0, gamma: -2072.792}
  stopping: {source_threshold: 985.0, confirm_ticks: 3}   # ~1 m from the source

autopilot:
  kind: mock
  flavour: ardupilot
  speedup: 10.0
  ekf_ready_s: 3.0

vehicles:
  - {name: alpha, sysid: 1, start_ne_m: [30.0, 20.0]}
  - {name: bravo, sysid: 2, start_ne_m: [-25.0, 15.0]}

flight:
  altitude_m: 5.0
  max_flight_time_s: 120.0
