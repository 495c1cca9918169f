# The turbulent demo (configs/turbulent_demo.yaml) in a room with a chicane, as
# `gasswarm experiment turbulent`'s "walls" setting: two partial walls across the way between
# the starts and the source, each leaving 8 m of the room open, on alternate sides. The walls are
# the site map (site.walls_ne_m): the puffs go round them, and the safety envelope keeps every
# vehicle more than safety.wall_clearance_m off them, a command into one sliding along it and
# round its end (bridge/wall_following.py). The room's sides are the geofence.
name: turbulent_walls
seed: 3
origin: {lat_deg: -35.363261, lon_deg: 149.165230, alt_amsl_m: 584.0}

plume:
  kind: puff
  source_ne_m: [0.0, 0.0]
  source_height_m: 5.0        # at the flight altitude
  emission_rate_gps: 1.0
  release_rate_hz: 10.0
  wind_speed_mps: 1.0
  wind_from_deg: 270.0        # from the west: the puffs go east
  meander_sigma_mps: 0.3
  meander_tau_s: 5.0
  meander_region_m: [-10.0, 10.0, -5.0, 35.0]
  puff_walk_mps: 0.1
  diffusivity_m2ps: 0.02
  max_age_s: 60.0
  warm_up_s: 60.0

sensors:
  kind: simulated
  geometry: {kind: ring, count: 4, radius_m: 0.2}
  noise_sigma: 0.5            # mg/m^3
  anemometer_sigma_mps: 0.1

controller:
  kind: swarm_belief
  threshold: 5.0              # mg/m^3: a reading above it is a hit (ten times the noise)
  speed_mps: 1.0
  search_area: {north_m: [-10.0, 10.0], east_m: [-5.0, 35.0], cell_m: 1.0}
  # it declares the source itself (posterior tight, there, a hit: controllers/swarm_belief.py);
  # a mean-level threshold would not do: a burst 9 m downwind read 338 mg/m^3 on the mock. No
  # no-progress rule: in an intermittent plume the best level is a lucky burst; the flight time
  # (flight.max_flight_time_s) ends a search that finds nothing. Once one has found it, the
  # others end their seeks (held_off) when they stand at their stand-offs behind it

autopilot:
  kind: mock
  flavour: ardupilot
  speedup: 10.0
  ekf_ready_s: 3.0

vehicles:
  - {name: alpha, sysid: 1, start_ne_m: [-4.0, 28.0]}
  - {name: bravo, sysid: 2, start_ne_m: [0.0, 30.0]}
  - {name: charlie, sysid: 3, start_ne_m: [4.0, 26.0]}

flight:
  altitude_m: 5.0
  control_rate_hz: 5.0
  setpoint_rate_hz: 10.0
  max_flight_time_s: 150.0

safety:
  min_separation_m: 2.0
  max_speed_mps: 2.0
  max_accel_mps2: 4.0
  # the room: 20 m across, 40 m downwind of the source's upwind wall
  geofence: {kind: polygon, vertices_ne_m: [[-10.0, -5.0], [10.0, -5.0], [10.0, 35.0], [-10.0, 35.0]]}
  wall_clearance_m: 1.0      # no vehicle within 1 m of a wall (the envelope aims 1 m further off)
  alt_min_m: 2.0
  alt_max_m: 15.0
  safe_action: land

site:
  # [n0, e0, n1, e1]: 8 m open at north 2..10 past the first, at -10..-2 past the second
  walls_ne_m:
    - [-10.0, 12.0, 2.0, 12.0]
    - [-2.0, 20.0, 10.0, 20.0]

output:
  dir: runs
  log_format: jsonl
