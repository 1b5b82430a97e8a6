# Rooms off a hallway, written for the schedule's field runs and run as it came (not tuned on):
# a hallway 10 dm wide (two robots pass) with three rooms on each side, each room entered by one
# door 5 dm wide in the hallway's wall. Eight robots tour the rooms, crosswise and along, so
# robots meet at every door going in and coming out. Units: decimetres, seconds, compass degrees.
name: rooms

map:
  bounds: [0, 0, 90, 40]
  walls:
    - [[0, 0], [90, 0], [90, 40], [0, 40], [0, 0]]
    # the hallway's north wall, door gaps at x 12.5..17.5, 42.5..47.5, 72.5..77.5
    - [[0, 25], [12.5, 25]]
    - [[17.5, 25], [42.5, 25]]
    - [[47.5, 25], [72.5, 25]]
    - [[77.5, 25], [90, 25]]
    # its south wall, the same gaps
    - [[0, 15], [12.5, 15]]
    - [[17.5, 15], [42.5, 15]]
    - [[47.5, 15], [72.5, 15]]
    - [[77.5, 15], [90, 15]]
    # walls between the rooms
    - [[30, 25], [30, 40]]
    - [[60, 25], [60, 40]]
    - [[30, 0], [30, 15]]
    - [[60, 0], [60, 15]]
  rooms:
    RN1: [[0, 25], [30, 25], [30, 40], [0, 40]]
    RN2: [[30, 25], [60, 25], [60, 40], [30, 40]]
    RN3: [[60, 25], [90, 25], [90, 40], [60, 40]]
    RS1: [[0, 0], [30, 0], [30, 15], [0, 15]]
    RS2: [[30, 0], [60, 0], [60, 15], [30, 15]]
    RS3: [[60, 0], [90, 0], [90, 15], [60, 15]]
    HALL: [[0, 15], [90, 15], [90, 25], [0, 25]]
  locations:
    N1: {center: [15, 33], radius: 3}
    N2: {center: [45, 33], radius: 3}
    N3: {center: [75, 33], radius: 3}
    S1: {center: [15, 7], radius: 3}
    S2: {center: [45, 7], radius: 3}
    S3: {center: [75, 7], radius: 3}

graph:
  nodes:
    N1: location
    N2: location
    N3: location
    S1: location
    S2: location
    S3: location
    DN1: [15, 25]
    DN2: [45, 25]
    DN3: [75, 25]
    DS1: [15, 15]
    DS2: [45, 15]
    DS3: [75, 15]
    H1: [15, 20]
    H2: [45, 20]
    H3: [75, 20]
  twoway:
    - [N1, DN1]
    - [N2, DN2]
    - [N3, DN3]
    - [S1, DS1]
    - [S2, DS2]
    - [S3, DS3]
    - [DN1, H1]
    - [DN2, H2]
    - [DN3, H3]
    - [DS1, H1]
    - [DS2, H2]
    - [DS3, H3]
    - [H1, H2]
    - [H2, H3]

robots:
  - {name: K1, start: [5, 35, 90], mission: A}
  - {name: K2, start: [5, 5, 90], mission: B}
  - {name: K3, start: [40, 36, 180], mission: C}
  - {name: K4, start: [85, 35, 270], mission: D}
  - {name: K5, start: [85, 5, 270], mission: E}
  - {name: K6, start: [50, 4, 0], mission: F}
  - {name: K7, start: [25, 20, 90], mission: D}
  - {name: K8, start: [65, 20, 270], mission: E}

robot_defaults:
  radius: 1.25
  max_speed: 5.0
  max_accel: 5.0
  max_turn_rate: 120.0
  max_turn_accel: 240.0

specs:
  trajectory: {file: ../../specs/safety.rv, properties: [CA]}
  route: {file: ../../specs/routes.rv, properties: [SP]}
  mission:
    file: rooms.rv
    missions: [A, B, C, D, E, F]

simulation:
  time_step: 0.2
  duration: 600
  seed: 1

planner:
  velocity_grid: [5, 9]
  angular_grid_exponent: 3
  horizon: 2.0
  safety_margin: 0.25
  weights: {speed: 0.3, goal_distance: 4.0, clearance: 0.5, heading: 0.5}
  clearance_cap: 3.0
  waypoint_radius: 2.5
  stuck_time: 4.0
  grid_resolution: 0.5
