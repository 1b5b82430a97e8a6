# The office of scenarios/office.yaml on an occupancy grid: its walls rasterised to cells of
# 0.125 dm (1/10 of the robots' radius) and saved as a Nav2 map, scenarios/maps/office_grid.yaml
# (made by `PYTHONPATH=. python bench/maps.py --write-office-grid`), with no `graph:`: rvspec
# makes the route graph from the grid (docs/graphs.md). Rooms, locations, lanes, robots and
# specs are the office's (the route spec without ND, which names the office's door D6A).
# Units: decimetres (the grid's resolution is in decimetres too), seconds, compass degrees.
# Schema: docs/scenario.md, the grid: docs/maps.md
name: office_grid_generated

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
  route: {file: ../specs/routes.rv, properties: [SP]}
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
