# The office of scenarios/office.yaml on an occupancy grid: its walls rasterised to cells of
# 0.125 dm (1/10 of the robots' radius) and saved as a Nav2 map, scenarios/maps/office_grid.yaml
# (made by `PYTHONPATH=. python bench/maps.py --write-office-grid`). Everything else, rooms,
# locations, lanes, graph, robots and specs, is the office's.
# Units: decimetres (the grid's resolution is in decimetres too), seconds, compass degrees.
# Schema: docs/scenario.md, the grid: docs/maps.md
name: office_grid

map:
  occupancy: maps/office_grid.yaml   # the grid's extent is the map's bounds

  # Rooms are closed by their walls and by the lines across their doors.
  rooms:
    R1: [[0, 35.3], [35, 35.3], [40, 40.3], [40, 57.6], [0, 57.6]]
    R2: [[53, 57.6], [53, 40.3], [58, 35.3], [80, 35.3], [80, 57.6]]
    R3: [[80, 35.3], [102.4, 35.3], [102.4, 57.6], [80, 57.6]]
    R4: [[0, 0], [22.5, 0], [22.5, 22.3], [0, 22.3]]
    R5: [[22.5, 0], [40, 0], [40, 17.3], [35, 22.3], [22.5, 22.3]]
    R6: [[53, 0], [102.4, 0], [102.4, 22.3], [58, 22.3], [53, 17.3]]

  locations:
    A: {center: [80, 10], radius: 5}
    B: {center: [70, 50], radius: 5}
    C: {center: [32, 15], radius: 5}
    D: {center: [30, 45], radius: 5}

  oneway:
    eastway:
      heading_deg: 90
      polygons:
        - [[10, 22.3], [16.5, 28.8], [28.5, 28.8], [35, 22.3]]
        - [[58, 22.3], [64.5, 28.8], [85.9, 28.8], [92.4, 22.3]]
    westway:
      heading_deg: 270
      polygons:
        - [[10, 35.3], [16.5, 28.8], [28.5, 28.8], [35, 35.3]]
        # the notch under door D2 lets robots leave the westway into R2
        - [[58, 35.3], [64.5, 28.8], [85.9, 28.8], [92.4, 35.3], [75, 35.3], [72.5, 32.3], [70, 35.3]]

# The paper's topological map (figure 2, right). Node names are the ones the
# specs use; the figure ids are in the comments.
graph:
  nodes:
    D1:  [7.5, 35.3]     # 01
    D4:  [7.5, 22.5]     # 02
    D5:  [22.5, 7.5]     # 03
    D6A: [53, 7.5]       # 04
    D2:  [72.5, 35.3]    # 05
    D3:  [94.9, 35.3]    # 06
    D6B: [94.9, 22.5]    # 07
    N08: [61.25, 31.65]  # 08
    N09: [61.25, 25.15]  # 09
    N10: [89.15, 31.65]  # 10
    N11: [89.15, 25.15]  # 11
    N12: [13.25, 31.65]  # 12
    N13: [13.25, 25.15]  # 13
    N14: [31.75, 31.65]  # 14
    N15: [31.75, 25.15]  # 15
    A: location          # a
    B: location          # b
    C: location          # c
    D: location          # d
  directed:
    - [N14, N12]   # 14->12
    - [N12, D1]    # 12->01
    - [N12, N13]   # 12->13
    - [N12, D4]    # 12->02
    - [D4, N13]    # 02->13
    - [N13, N15]   # 13->15
    - [N15, N09]   # 15->09
    - [N09, N11]   # 09->11
    - [N11, D6B]   # 11->07
    - [D6A, N14]   # 04->14
    - [D6A, N09]   # 04->09
    - [N15, N14]   # 15->14
    - [N08, N14]   # 08->14
    - [N10, N08]   # 10->08
    - [N11, N10]   # 11->10
    - [N08, N09]   # 08->09
    - [D3, N10]    # 06->10
    - [N11, D3]    # 11->06
    - [N10, D2]    # 10->05
    - [D2, N08]    # 05->08
    - [N08, D6A]   # 08->04
    - [D1, N13]    # 01->13
    - [D6B, N10]   # 07->10
    - [N15, D6A]   # 15->04
  twoway:
    - [D1, D4]     # 01-02
    - [D4, D5]     # 02-03
    - [D6A, D6B]   # 04-07
    - [D6B, D3]    # 07-06
    - [D1, D]      # 01-d
    - [D2, B]      # 05-b
    - [D6B, A]     # 07-a
    - [D6A, A]     # 04-a
    - [D5, C]      # 03-c

robots:
  - {name: G1, start: [20, 50, 90], mission: M1}
  - {name: G2, start: [90, 48, 180], mission: M2}
  - {name: G3, start: [10, 10, 0], mission: M3}
  - {name: G4, start: [65, 12, 270], mission: M4}

# Defaults for every robot; a robot entry may override any of these.
robot_defaults:
  radius: 1.25            # dm
  max_speed: 5.0          # dm/s
  max_accel: 5.0          # dm/s^2
  max_turn_rate: 120.0    # deg/s
  max_turn_accel: 240.0   # deg/s^2

specs:
  trajectory: {file: ../specs/safety.rv, properties: [CA, OWE, OWW]}
  route: {file: ../specs/routes.rv, properties: [ND, SP]}
  mission:
    file: ../specs/missions.rv
    missions: [M1, M2, M3, M4]
    titles: {M1: "(C;(B|D);A)*", M2: "(A;B;C)*", M3: "A;(D;B;C)*", M4: "(A;B;(C|D))*"}

simulation:
  time_step: 0.2          # s, one control step
  duration: 600           # s
  seed: 7

planner:
  velocity_grid: [5, 9]   # changes of angular x forward velocity (paper: 5 x 9)
  angular_grid_exponent: 3  # spacing of the angular changes: 1 even, 3 fine near "no change"
  horizon: 2.0            # s of rollout per candidate
  safety_margin: 0.25     # dm the footprint is grown by for dangerously_close
  weights: {speed: 0.3, goal_distance: 4.0, clearance: 0.5, heading: 0.5}
  clearance_cap: 3.0      # dm; clearance beyond this earns nothing more
  waypoint_radius: 2.5    # dm; a sub-goal node counts as reached within this
  stuck_time: 4.0         # s without progress before the robot re-plans / yields
  grid_resolution: 0.5    # dm, of the geodesic distance fields to sub-goals
