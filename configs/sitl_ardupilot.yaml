# The demo scenario flown against 3 ArduCopter SITL instances that you start yourself.
# Ports and ids per shared/PROTOCOLS.md: instance -I i serves MAVLink on TCP 5760 + 10 i;
# --auto-sysid gives instance i sysid i + 1 (without it every instance says sysid 1: then set
# sysid: 1 for all three, the runner tells vehicles apart by link). Start each at its spot:
#   sim_vehicle.py -v ArduCopter -I 0 --auto-sysid -l -35.3633151,149.1656151,584,0
#   sim_vehicle.py -v ArduCopter -I 1 --auto-sysid -l -35.3632610,149.1656701,584,0
#   sim_vehicle.py -v ArduCopter -I 2 --auto-sysid -l -35.3632069,149.1655601,584,0
# (35/40/30 m east of the origin: the same starts as configs/demo.yaml). The plume is sampled at
# each vehicle's reported position. Arming waits for the EKF (about 40 s after boot).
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
  speedup: 1.0           # = SITL's SIM_SPEEDUP

vehicles:
  - {name: alpha, sysid: 1, connection: "tcp:127.0.0.1:5760"}
  - {name: bravo, sysid: 2, connection: "tcp:127.0.0.1:5770"}
  - {name: charlie, sysid: 3, connection: "tcp:127.0.0.1:5780"}

flight:
  altitude_m: 5.0
  control_rate_hz: 10.0
  setpoint_rate_hz: 10.0
  max_flight_time_s: 120.0

output:
  dir: runs
  log_format: jsonl
