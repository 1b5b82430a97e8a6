# A ring around a solid block, written for the liveness tests (no door anywhere, nobody tuned
# the stack for it): the north side of the ring is a corridor 6 dm wide (two robots cannot pass
# there, so it is taken one way at a time), the south side 10 dm (two robots pass). Seven robots
# shuttle between the west and the east side, straight across and crosswise, so they meet in
# both corridors in both directions. Units: decimetres, seconds, compass degrees.
# Schema: docs/scenario.md
name: ring

map:
  bounds: [0, 0, 70, 50]
  walls:
    - [[0, 0], [70, 0], [70, 50], [0, 50], [0, 0]]          # the hall
    - [[15, 10], [55, 10], [55, 44], [15, 44], [15, 10]]    # the block (closed: solid)
  rooms:
    WEST: [[0, 0], [15, 0], [15, 50], [0, 50]]
    EAST: [[55, 0], [70, 0], [70, 50], [55, 50]]
    NORTH: [[15, 44], [55, 44], [55, 50], [15, 50]]
    SOUTH: [[15, 0], [55, 0], [55, 10], [15, 10]]
  locations:
    L1: {center: [7, 37], radius: 3}
    L2: {center: [7, 15], radius: 3}
    R1: {center: [63, 37], radius: 3}
    R2: {center: [63, 15], radius: 3}

graph:
  nodes:
    L1: location
    L2: location
    R1: location
    R2: location
    WH: [7, 26]
    EH: [63, 26]
    NW: [8, 46]
    NE: [62, 46]
    SW: [8, 5]
    SE: [62, 5]
  twoway:
    - [L1, WH]
    - [L2, WH]
    - [R1, EH]
    - [R2, EH]
    - [L1, NW]
    - [L2, SW]
    - [R1, NE]
    - [R2, SE]
    - [WH, NW]
    - [WH, SW]
    - [EH, NE]
    - [EH, SE]
    - [NW, NE]
    - [SW, SE]

robots:
  - {name: P1, start: [4, 42, 90], mission: SHUTTLE_1}
  - {name: P2, start: [66, 42, 270], mission: SHUTTLE_3}
  - {name: P3, start: [4, 10, 90], mission: SHUTTLE_2}
  - {name: P4, start: [66, 10, 270], mission: SHUTTLE_4}
  - {name: P5, start: [11, 30, 0], mission: SHUTTLE_1}
  - {name: P6, start: [59, 30, 0], mission: CROSS_2}
  - {name: P7, start: [4, 24, 90], mission: CROSS_1}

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
    file: ring.rv
    missions: [SHUTTLE_1, SHUTTLE_2, SHUTTLE_3, SHUTTLE_4, CROSS_1, CROSS_2]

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
