# A T-junction, written after the traffic scheme and run as it came: three halls (west, east,
# south) whose one-lane corridors (5 dm wide, under the passing width 6 R + 4 m = 8.5 dm) meet
# in a small open square. Six robots shuttle and tour between the halls, so every corridor is
# used both ways and every pair of routes shares a corridor. No doors, no one-way lanes.
name: tjunction

map:
  bounds: [0, 0, 80, 40]
  walls:
    # one closed outline of the free space: west hall, corridor, square, corridors east and
    # south, east hall, south hall
    - [[0, 20], [20, 20], [20, 27.5], [35, 27.5], [35, 25], [37.5, 25], [37.5, 15], [30, 15],
       [30, 0], [50, 0], [50, 15], [42.5, 15], [42.5, 25], [45, 25], [45, 27.5], [60, 27.5],
       [60, 20], [80, 20], [80, 40], [60, 40], [60, 32.5], [45, 32.5], [45, 35], [35, 35],
       [35, 32.5], [20, 32.5], [20, 40], [0, 40], [0, 20]]
  rooms:
    WEST: [[0, 20], [20, 20], [20, 40], [0, 40]]
    EAST: [[60, 20], [80, 20], [80, 40], [60, 40]]
    SOUTH: [[30, 0], [50, 0], [50, 15], [30, 15]]
    SQUARE: [[35, 25], [45, 25], [45, 35], [35, 35]]
  locations:
    WA: {center: [8, 30], radius: 3}
    EA: {center: [72, 30], radius: 3}
    SA: {center: [40, 6], radius: 3}

graph:
  nodes:
    WA: location
    EA: location
    SA: location
    W: [15, 30]
    E: [65, 30]
    S: [40, 11]
    J: [40, 30]
  twoway:
    - [WA, W]
    - [EA, E]
    - [SA, S]
    - [W, J]
    - [E, J]
    - [S, J]

robots:
  - {name: T1, start: [4, 36, 90], mission: WEST_EAST}
  - {name: T2, start: [76, 24, 270], mission: TOUR}
  - {name: T3, start: [34, 4, 0], mission: SOUTH_EAST}
  - {name: T4, start: [4, 24, 90], mission: BACKWARDS}
  - {name: T5, start: [76, 36, 270], mission: WEST_SOUTH}
  - {name: T6, start: [46, 4, 0], mission: TOUR}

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
    file: tjunction.rv
    missions: [WEST_EAST, SOUTH_EAST, WEST_SOUTH, TOUR, BACKWARDS]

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
