# A QRC-like course for the Go2 (after the ICRA 2024 Quadruped Robot Challenge, the QRC 2024 Go2 paper Sec. 3.2),
# shortened to about 13 m, built from boxes (leglab.models.course) and scaled down to what the shipped blind
# low-speed policy (trained on flat ground only) can sometimes cross: 5 mm ramp slabs, 2 cm steps, 3 cm bars.
# The course runs along +x; the robot starts at x = 0, y = 0 facing +x. Units: m, deg.
name: qrc_like
corridor_width_m: 2.0
wall_height_m: 0.5
wall_thickness_m: 0.1
goal_x_m: 13.0
# the path ends 0.8 m past the goal line: the path follower stops 0.2 m before its last waypoint
waypoints_m: [[0.0, 0.0], [4.5, 0.0], [6.0, 0.15], [7.2, -0.1], [8.4, 0.0], [13.8, 0.0]]
sections:
  # crossing ramps: two ramps up to 5 cm and down (about 5 deg), diagonal (+-15 deg yaw), staircases of 5 mm slabs
  - name: crossing_ramps
    kind: ramps
    x_start_m: 1.0
    length_m: 2.4
    height_m: 0.05
    step_m: 0.005
    count: 2
    width_m: 1.9
    yaw_deg: 15.0
  # pallet steps: two 2 cm steps up, a landing, two down
  - name: pallet_steps
    kind: steps
    x_start_m: 3.7
    length_m: 2.0
    height_m: 0.02
    count: 2
    width_m: 1.9
  # obstacle field: 0.25 m pillars the path follower avoids from its range scan
  - name: obstacle_field
    kind: obstacles
    x_start_m: 6.0
    length_m: 2.0
    obstacle_size_m: 0.25
    obstacles_xy_m: [[0.4, 0.25], [0.9, -0.45], [1.4, 0.35], [1.7, -0.2]]
  # narrow passage: a 0.55 m gap (the Go2 is about 0.31 m wide at the hips' outer edges + feet)
  - name: narrow_passage
    kind: narrow
    x_start_m: 8.6
    length_m: 1.0
    gap_m: 0.55
    center_y_m: 0.0
  # crate stepfield: a grid of 3 cm bars with 0.2 m cells that traps feet
  - name: bar_grid
    kind: bar_grid
    x_start_m: 10.2
    length_m: 2.0
    height_m: 0.03
    spacing_m: 0.2
    bar_width_m: 0.03
    width_m: 1.9
