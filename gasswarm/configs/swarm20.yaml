# 20 vehicles seek one Gaussian-plume source by vector-sum, each on its own 6 sensors. Vector-sum
# has no collision avoidance: they all converge on the source. The safety envelope keeps them
# min_separation_m apart (from their shared telemetry), inside a geofence and an altitude band.
name: swarm20
seed: 7
origin: {lat_deg: -35.363261, lon_deg: 149.165230, alt_amsl_m: 584.0}

plume:
  kind: gaussian
  source_ne_m: [0.0, 0.0]
  source_height_m: 5.0      # a release at the flight altitude (a vent or a tank top)
  emission_rate_gps: 1.0
  wind_speed_mps: 2.0
  wind_from_deg: 270.0      # from the west: the plume spreads towards +east
  stability: D
  sigma0_m: 0.5

sensors:
  kind: simulated
  geometry: {kind: ring, count: 6, radius_m: 0.25}
  noise_sigma: 0.02         # mg/m^3, per sensor per reading

controller:
  kind: vector_sum
  speed_mps: 2.0  # the cruise speed along M
  stopping:
    # mean reading at which the vehicle declares the source found: an alarm level the
    # operator chooses; in this plume it is reached about 1.3 m downwind of the source
    source_threshold: 230.0
    confirm_ticks: 3
    no_progress_s: 30.0

autopilot:
  kind: mock
  flavour: ardupilot
  speedup: 5.0
  ekf_ready_s: 3.0

vehicles:
  - {name: v01, sysid: 1, start_ne_m: [-9.0, 26.0]}
  - {name: v02, sysid: 2, start_ne_m: [-3.0, 26.0]}
  - {name: v03, sysid: 3, start_ne_m: [3.0, 26.0]}
  - {name: v04, sysid: 4, start_ne_m: [9.0, 26.0]}
  - {name: v05, sysid: 5, start_ne_m: [-9.0, 32.0]}
  - {name: v06, sysid: 6, start_ne_m: [-3.0, 32.0]}
  - {name: v07, sysid: 7, start_ne_m: [3.0, 32.0]}
  - {name: v08, sysid: 8, start_ne_m: [9.0, 32.0]}
  - {name: v09, sysid: 9, start_ne_m: [-9.0, 38.0]}
  - {name: v10, sysid: 10, start_ne_m: [-3.0, 38.0]}
  - {name: v11, sysid: 11, start_ne_m: [3.0, 38.0]}
  - {name: v12, sysid: 12, start_ne_m: [9.0, 38.0]}
  - {name: v13, sysid: 13, start_ne_m: [-9.0, 44.0]}
  - {name: v14, sysid: 14, start_ne_m: [-3.0, 44.0]}
  - {name: v15, sysid: 15, start_ne_m: [3.0, 44.0]}
  - {name: v16, sysid: 16, start_ne_m: [9.0, 44.0]}
  - {name: v17, sysid: 17, start_ne_m: [-9.0, 50.0]}
  - {name: v18, sysid: 18, start_ne_m: [-3.0, 50.0]}
  - {name: v19, sysid: 19, start_ne_m: [3.0, 50.0]}
  - {name: v20, sysid: 20, start_ne_m: [9.0, 50.0]}

flight:
  altitude_m: 5.0
  control_rate_hz: 10.0
  setpoint_rate_hz: 10.0
  max_flight_time_s: 120.0

safety:
  max_speed_mps: 3.0
  max_accel_mps2: 3.0
  min_separation_m: 3.0
  separation_buffer_m: 1.5   # a dense crowd: more margin for telemetry lag (the layer aims at 4.5 m)
  geofence: {kind: circle, centre_ne_m: [0.0, 25.0], radius_m: 45.0}
  alt_min_m: 2.0
  alt_max_m: 15.0
  safe_action: land

output:
  dir: runs
  log_format: jsonl
