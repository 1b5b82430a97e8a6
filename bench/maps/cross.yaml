# A crossing, written for the schedule's field runs and run as it came (not tuned on): four
# halls (west, east, north, south) whose one-lane corridors (5 dm wide, under the passing
# width) meet in a small open square. Eight robots shuttle between opposite halls and tour all
# four, both ways round, so every corridor is used both ways and every route crosses the square.
# Units: decimetres, seconds, compass degrees.
name: cross

map:
  bounds: [0, 0, 80, 80]
  walls:
    - [[0, 25], [15, 25], [15, 37.5], [35, 37.5], [35, 35], [37.5, 35], [37.5, 15], [25, 15],
       [25, 0], [55, 0], [55, 15], [42.5, 15], [42.5, 35], [45, 35], [45, 37.5], [65, 37.5],
       [65, 25], [80, 25], [80, 55], [65, 55], [65, 42.5], [45, 42.5], [45, 45], [42.5, 45],
       [42.5, 65], [55, 65], [55, 80], [25, 80], [25, 65], [37.5, 65], [37.5, 45], [35, 45],
       [35, 42.5], [15, 42.5], [15, 55], [0, 55], [0, 25]]
  rooms:
    WEST: [[0, 25], [15, 25], [15, 55], [0, 55]]
    EAST: [[65, 25], [80, 25], [80, 55], [65, 55]]
    NORTH: [[25, 65], [55, 65], [55, 80], [25, 80]]
    SOUTH: [[25, 0], [55, 0], [55, 15], [25, 15]]
    SQUARE: [[35, 35], [45, 35], [45, 45], [35, 45]]
  locations:
    WA: {center: [6, 40], radius: 3}
    EA: {center: [74, 40], radius: 3}
    NA: {center: [40, 74], radius: 3}
    SA: {center: [40, 6], radius: 3}

graph:
  nodes:
    WA: location
    EA: location
    NA: location
    SA: location
    W: [11, 40]
    E: [69, 40]
    N: [40, 69]
    S: [40, 11]
    J: [40, 40]
  twoway:
    - [WA, W]
    - [EA, E]
    - [NA, N]
    - [SA, S]
    - [W, J]
    - [E, J]
    - [N, J]
    - [S, J]

robots:
  - {name: C1, start: [4, 50, 90], mission: WE}
  - {name: C2, start: [76, 30, 270], mission: EW}
  - {name: C3, start: [30, 76, 180], mission: NS}
  - {name: C4, start: [50, 4, 0], mission: SN}
  - {name: C5, start: [4, 30, 90], mission: CLOCK}
  - {name: C6, start: [76, 50, 270], mission: ANTI}
  - {name: C7, start: [50, 76, 180], mission: NE}
  - {name: C8, start: [30, 4, 0], mission: SW}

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
    file: cross.rv
    missions: [WE, EW, NS, SN, CLOCK, ANTI, NE, SW]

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
