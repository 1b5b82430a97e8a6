# The turtlebot3 world (ROBOTIS' TurtleBot3 Gazebo world: a hexagonal arena with nine
# pillars) on the map Nav2 ships for it, with no `graph:` (rvspec makes one from the map,
# docs/graphs.md; scenarios/turtlebot3_world.yaml is the same with Nav2's Route Server graph):
#   maps/turtlebot3_world.pgm: navigation2's nav2_bringup/maps/tb3_sandbox.pgm (byte for byte
#     the nav2_bringup/maps/turtlebot3_world.pgm it had from 2019; a SLAM map of the world);
#     maps/turtlebot3_world.yaml: its tb3_sandbox.yaml with the image renamed;
# from https://github.com/ros-navigation/navigation2 at commit a3a97043ee93, Apache-2.0
# (navigation2's LICENSE and the packages' package.xml; the world itself is ROBOTIS'
# turtlebot3_simulations, Apache-2.0).
# Units: metres (the map's), seconds, compass degrees. The robots are TurtleBot3 Burgers
# (radius about 0.1 m, 0.22 m/s). Schema: docs/scenario.md, docs/maps.md, docs/graphs.md.
name: turtlebot3_world_generated

map:
  occupancy: maps/turtlebot3_world.yaml
  locations:                     # at the Nav2 graph's nodes on the four sides
    SOUTH: {center: [0.0, -1.7446], radius: 0.2}
    EAST: {center: [2.0, 0.2554], radius: 0.2}
    NORTH: {center: [0.0, 2.2554], radius: 0.2}
    WEST: {center: [-2.0, 0.2554], radius: 0.2}


robots:
  - {name: B1, start: [-0.6, -0.3446, 90], mission: TOUR}
  - {name: B2, start: [0.6, 0.8554, 270], mission: TOUR_BACK}
  - {name: B3, start: [-0.6, 0.8554, 90], mission: ACROSS}
  - {name: B4, start: [0.6, -0.3446, 0], mission: UP_DOWN}

robot_defaults:
  radius: 0.1             # m
  max_speed: 0.22         # m/s
  max_accel: 0.5          # m/s^2
  max_turn_rate: 120.0    # deg/s
  max_turn_accel: 240.0   # deg/s^2

specs:
  trajectory: {file: ../specs/safety.rv, properties: [CA]}
  route: {file: ../specs/routes.rv, properties: [SP]}
  mission:
    file: turtlebot3_world.rv
    missions: [TOUR, TOUR_BACK, ACROSS, UP_DOWN]

simulation:
  time_step: 0.2
  duration: 600
  seed: 1

planner:                  # the office's settings in robot radii, in metres
  safety_margin: 0.02
  weights: {speed: 0.3, goal_distance: 4.0, clearance: 0.5, heading: 0.5}
  angular_grid_exponent: 3
  clearance_cap: 0.24
  waypoint_radius: 0.2
  grid_resolution: 0.04
