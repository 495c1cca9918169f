# The demo scenario on 3 ArduCopter SITL instances that the runner starts itself, each at its
# start_ne_m (the geodetic point of it from `origin`): `gasswarm fly configs/sitl_ardupilot.yaml`.
# The SITL binary: autopilot.binary, else $ARDUPILOT_SITL, else `arducopter` on PATH; its
# parameter defaults: autopilot.defaults, else $ARDUPILOT_SITL_DEFAULTS, else copter.parm beside
# the binary. Instance i serves MAVLink on TCP 5760 + 10 i with SYSID_THISMAV = the vehicle's
# sysid (shared/PROTOCOLS.md). `gasswarm sitl up configs/sitl_ardupilot.yaml` starts the
# instances alone (for a GCS, or a bridge of your own). Arming waits for the EKF (about 35 s of
# sim time after boot). To fly SITL instances you start yourself, use autopilot kind: external
# with a `connection` per vehicle.
name: sitl_ardupilot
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
  kind: sitl
  flavour: ardupilot
  speedup: 1.0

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
  # as in demo.yaml: without it the three meet, and land, at the source
  min_separation_m: 2.0
  max_speed_mps: 3.0
  max_accel_mps2: 6.0
  # ArduCopter brakes at 2.5 m/s^2 with a jerk limit of 5 m/s^3 (WPNAV_ACCEL, PSC_JERK_XY):
  # stopping distances (to the others, to the fence) are taken at 2 m/s^2
  braking_decel_mps2: 2.0
  # its response (fitted: dead time 0.1 s, time constant 0.5 s) before it brakes
  response_time_s: 0.6
  geofence: {kind: circle, centre_ne_m: [0.0, 20.0], radius_m: 40.0}
  alt_min_m: 2.0
  alt_max_m: 15.0
  safe_action: land

output:
  dir: runs
  log_format: jsonl
