# Two rooms joined by a one-lane corridor (4 dm wide: one robot of radius 1.25 with its
# margin fits, two side by side do not). Two robots in each room must get to the other one.
# Units: decimetres, seconds, compass degrees. Schema: docs/scenario.md
name: corridor_swap

map:
  bounds: [0, 0, 90, 30]
  walls:
    - [[30, 17], [30, 30], [0, 30], [0, 0], [30, 0], [30, 13]]   # left room, door DL at x 30
    - [[30, 17], [60, 17]]                                       # the corridor's walls
    - [[30, 13], [60, 13]]
    - [[60, 17], [60, 30], [90, 30], [90, 0], [60, 0], [60, 13]] # right room, door DR at x 60
  rooms:
    WEST: [[0, 0], [30, 0], [30, 30], [0, 30]]
    CORRIDOR: [[30, 13], [60, 13], [60, 17], [30, 17]]
    EAST: [[60, 0], [90, 0], [90, 30], [60, 30]]
  locations:
    L1: {center: [10, 22], radius: 3}
    L2: {center: [10, 8], radius: 3}
    R1: {center: [80, 22], radius: 3}
    R2: {center: [80, 8], radius: 3}

graph:
  nodes:
    L1: location
    L2: location
    R1: location
    R2: location
    HL: [20, 15]
    DL: [30, 15]
    DR: [60, 15]
    HR: [70, 15]
  twoway:
    - [L1, HL]
    - [L2, HL]
    - [HL, DL]
    - [DL, DR]
    - [DR, HR]
    - [HR, R1]
    - [HR, R2]

robots:
  - {name: W1, start: [4, 22, 90], mission: TO_R1}
  - {name: W2, start: [4, 8, 90], mission: TO_R2}
  - {name: E1, start: [86, 22, 270], mission: TO_L1}
  - {name: E2, start: [86, 8, 270], mission: TO_L2}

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
    missions: [TO_L1, TO_L2, TO_R1, TO_R2]

simulation:
  time_step: 0.2
  duration: 120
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
