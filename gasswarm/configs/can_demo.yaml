# The demo plume flown on CAN sensor arrays: plume -> emulated board -> CAN frames -> bridge ->
# MAVLink -> autopilot, with no hardware. Three processes, started in this order:
#   gasswarm mock-autopilot --vehicles 2 --flavour ardupilot --speedup 2 --spawn=-6,35 --spawn=6,30 \
#       --origin=-35.363261,149.165230,584.0
#   gasswarm can-sim configs/can_demo.yaml      # one emulated board per vehicle (node 1, 2)
#   gasswarm fly configs/can_demo.yaml
# Both boards share one udp_multicast bus (python-can's software bus between processes); the
# node id keeps them apart. On real hardware each vehicle has its own bus: set `bus:` to e.g.
# {interface: socketcan, channel: can0, bitrate: 500000}. `gasswarm can-bench` shows the array.
# With ArduPilot SITL instead of the mock, point can-sim at a second MAVLink port (SERIAL1,
# tcp:127.0.0.1:5762 + 10 i), since SERIAL0 takes one client.
name: can_demo
seed: 11
origin: {lat_deg: -35.363261, lon_deg: 149.165230, alt_amsl_m: 584.0}

plume:
  kind: gaussian
  source_ne_m: [0.0, 0.0]
  source_height_m: 5.0
  emission_rate_gps: 1.0
  wind_speed_mps: 2.0
  wind_from_deg: 270.0
  stability: D

sensors:
  kind: can
  bus: {interface: udp_multicast, channel: 239.74.163.2, options: {port: 43113}}
  dbc: gas_sensor_array.dbc
  node_id: 1
  stale_s: 0.3          # vehicle seconds without a reading before a sensor is left out
  board_timeout_s: 3.0  # without a board heartbeat, every sensor is left out
  rate_hz: 50.0         # the emulated board's sample rate
  noise_sigma: 0.02
  sensors:              # a 6-sensor ring of 0.25 m; 0.01 mg/m^3 per count
    - {index: 0, position_body_m: [0.25, 0.0], gain: 0.01}
    - {index: 1, position_body_m: [0.125, 0.2165], gain: 0.01}
    - {index: 2, position_body_m: [-0.125, 0.2165], gain: 0.01}
    - {index: 3, position_body_m: [-0.25, 0.0], gain: 0.01}
    - {index: 4, position_body_m: [-0.125, -0.2165], gain: 0.01}
    - {index: 5, position_body_m: [0.125, -0.2165], gain: 0.01}

controller:
  kind: vector_sum
  speed_mps: 2.0  # the cruise speed along M
  stopping: {source_threshold: 230.0, confirm_ticks: 3, no_progress_s: 30.0}

autopilot:
  kind: external
  speedup: 2.0

vehicles:
  - {name: alpha, sysid: 1, connection: "tcp:127.0.0.1:5760", can_node_id: 1}
  - {name: bravo, sysid: 2, connection: "tcp:127.0.0.1:5770", can_node_id: 2}

flight:
  altitude_m: 5.0
  control_rate_hz: 10.0
  control_trigger: sensor   # decide on every complete CAN frame (50 Hz), at least at 10 Hz
  max_flight_time_s: 120.0

output:
  dir: runs
