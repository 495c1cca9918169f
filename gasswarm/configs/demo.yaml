# The default swarm: 3 vehicles on the mock autopilot (started by the runner) seek the source of
# a Gaussian plume from different starts downwind, each by vector-sum on its own 6 sensors.
name: demo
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
    no_progress_s: 15.0     # at a stand-off (held off) or lost: end the seek after this long

autopilot:
  kind: mock
  flavour: ardupilot
  speedup: 10.0
  ekf_ready_s: 3.0

vehicles:
  - {name: alpha, sysid: 1, start_ne_m: [-6.0, 35.0]}
  - {name: bravo, sysid: 2, start_ne_m: [0.0, 40.0]}
  - {name: charlie, sysid: 3, start_ne_m: [6.0, 30.0]}

flight:
  altitude_m: 5.0
  control_rate_hz: 10.0
  setpoint_rate_hz: 10.0
  max_flight_time_s: 120.0

safety:
  # vector-sum has no collision avoidance: without this layer the three meet at the source
  # (0.12 m apart, measured on the mock)
  min_separation_m: 2.0
  max_speed_mps: 3.0
  max_accel_mps2: 6.0       # above the airframe's own 4 m/s^2: a lower limit adds lag, and with
                            # link latency vector-sum then weaves across the plume
  geofence: {kind: circle, centre_ne_m: [0.0, 20.0], radius_m: 40.0}
  alt_min_m: 2.0
  alt_max_m: 15.0
  safe_action: land

output:
  dir: runs
  log_format: jsonl
