# A warehouse hall written for the navigation tests (not from the paper): three solid shelf
# blocks make four aisles between a west and an east bay, six robots shuttle between the bays
# in both directions. Units: decimetres, seconds, compass degrees. Schema: docs/scenario.md
name: warehouse

map:
  bounds: [0, 0, 80, 40]
  walls:
    - [[0, 0], [80, 0], [80, 40], [0, 40], [0, 0]]          # the hall
    - [[20, 8], [60, 8], [60, 12], [20, 12], [20, 8]]       # shelf blocks (closed: solid)
    - [[20, 18], [60, 18], [60, 22], [20, 22], [20, 18]]
    - [[20, 28], [60, 28], [60, 32], [20, 32], [20, 28]]
  rooms:
    WESTBAY: [[0, 0], [20, 0], [20, 40], [0, 40]]
    EASTBAY: [[60, 0], [80, 0], [80, 40], [60, 40]]
  locations:
    L1: {center: [8, 30], radius: 3}
    L2: {center: [8, 10], radius: 3}
    R1: {center: [72, 30], radius: 3}
    R2: {center: [72, 10], radius: 3}

graph:
  nodes:
    L1: location
    L2: location
    R1: location
    R2: location
    WH: [12, 20]
    EH: [68, 20]
    A0W: [16, 4]
    A0E: [64, 4]
    A1W: [16, 15]
    A1E: [64, 15]
    A2W: [16, 25]
    A2E: [64, 25]
    A3W: [16, 36]
    A3E: [64, 36]
  twoway:
    - [L1, WH]
    - [L2, WH]
    - [R1, EH]
    - [R2, EH]
    - [WH, A0W]
    - [WH, A1W]
    - [WH, A2W]
    - [WH, A3W]
    - [EH, A0E]
    - [EH, A1E]
    - [EH, A2E]
    - [EH, A3E]
    - [A0W, A0E]
    - [A1W, A1E]
    - [A2W, A2E]
    - [A3W, A3E]

robots:
  - {name: K1, start: [4, 34, 90], mission: SHUTTLE_1}
  - {name: K2, start: [4, 6, 90], mission: SHUTTLE_2}
  - {name: K3, start: [76, 34, 270], mission: SHUTTLE_3}
  - {name: K4, start: [76, 6, 270], mission: SHUTTLE_4}
  - {name: K5, start: [10, 16, 90], mission: SHUTTLE_2}
  - {name: K6, start: [70, 24, 270], mission: SHUTTLE_3}

robot_defaults:
  radius: 1.25
  max_speed: 5.0
  max_accel: 5.0
  max_turn_rate: 120.0
  max_turn_accel: 240.0

specs:
  trajectory: {file: ../specs/safety.rv, properties: [CA]}
  route: {file: ../specs/routes.rv, properties: [SP]}
  mission:
    file: swap.rv
    missions: [SHUTTLE_1, SHUTTLE_2, SHUTTLE_3, SHUTTLE_4]

simulation:
  time_step: 0.2
  duration: 300
  seed: 3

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
