# The demo scenario on 3 PX4 SITL instances with SIH (physics inside PX4, no Gazebo) that the
# runner starts itself, each at its start_ne_m: `gasswarm fly configs/sitl_px4.yaml`.
# The binary: autopilot.binary, else $PX4_SITL, else `px4` on PATH; its ROMFS: autopilot.etc,
# else $PX4_SITL_ETC, else the etc/ folder beside the binary's bin/. Instance i is MAVLink system
# i + 1 and sends its offboard link to UDP 14540 + i, so each vehicle's sysid picks its
# instance. `gasswarm sitl up configs/sitl_px4.yaml` starts the instances alone.
name: sitl_px4
seed: 7
origin: {lat_deg: 47.397742, lon_deg: 8.545594, alt_amsl_m: 488.0}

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
  flavour: px4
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
  # SIH's velocity estimate is off its own position track by 0.29 m/s rms: told to hold still
  # it crept 0.22 m/s. Measured and taken out of every setpoint (README, PX4 SIH)
  velocity_bias_tau_s: 1.0

safety:
  # as in demo.yaml: without it the three meet, and land, at the source
  min_separation_m: 2.0
  max_speed_mps: 3.0
  max_accel_mps2: 6.0
  # PX4 SIH brakes at about 1.5 m/s^2 (fitted) after a dead time, and its velocity hold creeps:
  # stopping distances (to the others, to the fence) are taken at 0.5 m/s^2, with 2 m kept on
  # top of min_separation_m (at max_accel_mps2 and 1 m a queue came 51 ticks inside 2 m)
  braking_decel_mps2: 0.5
  separation_buffer_m: 2.0
  # its response (fitted: dead time 0.1 s, time constant 1.4 s) before it brakes: without it
  # the braking profile let it overshoot a fence by 0.01 m
  response_time_s: 1.4
  geofence: {kind: circle, centre_ne_m: [0.0, 20.0], radius_m: 40.0}
  alt_min_m: 2.0
  alt_max_m: 15.0
  safe_action: land

output:
  dir: runs
  log_format: jsonl
