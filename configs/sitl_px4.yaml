# The demo scenario flown against 3 PX4 SITL instances that you start yourself.
# PX4 multi-instance SITL: instance i has MAV_SYS_ID = i + 1 and sends its offboard API link to
# UDP 14540 + i (shared/PROTOCOLS.md). Place the instances at the demo's starts (gz world is ENU:
# x east, y north), e.g. with PX4_GZ_MODEL_POSE="35,-6" / "40,0" / "30,6" and
#   PX4_SYS_AUTOSTART=4001 PX4_SIM_MODEL=gz_x500 ./build/px4_sitl_default/bin/px4 -i 0   (1, 2)
# The origin below is PX4's default home. The plume is sampled at each vehicle's reported position.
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
  speed_gain_mps: 2.0
  max_speed_mps: 3.0
  stopping:
    # mean reading at which the vehicle declares the source found: an alarm level the
    # operator chooses; in this plume it is reached about 1.3 m downwind of the source
    source_threshold: 230.0
    confirm_ticks: 3
    no_progress_s: 30.0

autopilot:
  kind: external
  speedup: 1.0

vehicles:
  - {name: alpha, sysid: 1, connection: "udpin:127.0.0.1:14540"}
  - {name: bravo, sysid: 2, connection: "udpin:127.0.0.1:14541"}
  - {name: charlie, sysid: 3, connection: "udpin:127.0.0.1:14542"}

flight:
  altitude_m: 5.0
  control_rate_hz: 10.0
  setpoint_rate_hz: 10.0
  max_flight_time_s: 120.0

output:
  dir: runs
  log_format: jsonl
