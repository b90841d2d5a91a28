# Coverage (thesis Fig. 4.8): the obstacle field of the moving-goal scene; a vehicle starting in the lower
# left sees what the obstacles do not hide within its sensor radius. Planar.
name: coverage
description: cover as much of the area as a circular sensor sees in a time horizon (thesis Fig. 4.8)
planar: true
plane_height: 0.1
bounds: {lower: [0, 0], upper: [40, 40]}
obstacles:
  - {name: block_sw, type: box, size: [8, 6, 1], position: [10, 12, 0.5]}
  - {name: block_s, type: box, size: [4, 10, 1], position: [22, 8, 0.5]}
  - {name: block_e, type: box, size: [6, 8, 1], position: [30, 18, 0.5]}
  - {name: block_c, type: box, size: [10, 4, 1], position: [18, 24, 0.5]}
  - {name: block_n, type: box, size: [6, 6, 1], position: [30, 32, 0.5]}
  - {name: block_nw, type: box, size: [5, 9, 1], position: [8, 31, 0.5]}
vehicle:
  geometry:
    - {type: sphere, radius: 0.3}
  color: [0.9, 0.75, 0.1, 1]
start: {position: [2, 2], heading: 0.0}
