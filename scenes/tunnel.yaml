# A car travelling in a tunnel (thesis Fig. 5.1): a corridor between two walls with disk and polygon
# obstacles inside; planar (x, y, heading), the car's body at 0.1 m above the floor. The disks are
# 24-gons (within 0.9 % of their radius): SceneGraph's distances between polytopes are exact to
# rounding, while for a cylinder's curved side GJK leaves ~1e-6 noise (which stalls SNOPT) and for
# cylinders and capsules errors of up to ~2e-6 in the distance and ~1e-3 in its direction (measured,
# tests/test_geometry.py).
name: tunnel
description: a car drives through a tunnel past disk and polygon obstacles (thesis Fig. 5.1)
planar: true
plane_height: 0.1
bounds: {lower: [0, -1.6], upper: [12, 1.6]}
obstacles:
  - {name: wall_south, type: box, size: [12.0, 0.4, 0.6], position: [6.0, -1.8, 0.3], color: [0.5, 0.5, 0.55, 1]}
  - {name: wall_north, type: box, size: [12.0, 0.4, 0.6], position: [6.0, 1.8, 0.3], color: [0.5, 0.5, 0.55, 1]}
  - name: disk_1   # a disk of radius 0.35 at (2.8, 0.25) as a 24-gon
    type: polygon
    vertices: [[3.1500, 0.2500], [3.1381, 0.3406], [3.1031, 0.4250], [3.0475, 0.4975], [2.9750, 0.5531], [2.8906, 0.5881], [2.8000, 0.6000], [2.7094, 0.5881], [2.6250, 0.5531], [2.5525, 0.4975], [2.4969, 0.4250], [2.4619, 0.3406], [2.4500, 0.2500], [2.4619, 0.1594], [2.4969, 0.0750], [2.5525, 0.0025], [2.6250, -0.0531], [2.7094, -0.0881], [2.8000, -0.1000], [2.8906, -0.0881], [2.9750, -0.0531], [3.0475, 0.0025], [3.1031, 0.0750], [3.1381, 0.1594]]
    z: [0.0, 0.6]
    color: [0.75, 0.3, 0.25, 1]
  - name: disk_2   # a disk of radius 0.4 at (6.2, -0.3) as a 24-gon
    type: polygon
    vertices: [[6.6000, -0.3000], [6.5864, -0.1965], [6.5464, -0.1000], [6.4828, -0.0172], [6.4000, 0.0464], [6.3035, 0.0864], [6.2000, 0.1000], [6.0965, 0.0864], [6.0000, 0.0464], [5.9172, -0.0172], [5.8536, -0.1000], [5.8136, -0.1965], [5.8000, -0.3000], [5.8136, -0.4035], [5.8536, -0.5000], [5.9172, -0.5828], [6.0000, -0.6464], [6.0965, -0.6864], [6.2000, -0.7000], [6.3035, -0.6864], [6.4000, -0.6464], [6.4828, -0.5828], [6.5464, -0.5000], [6.5864, -0.4035]]
    z: [0.0, 0.6]
    color: [0.75, 0.3, 0.25, 1]
  - name: disk_3   # a disk of radius 0.3 at (9.6, 0.3) as a 24-gon
    type: polygon
    vertices: [[9.9000, 0.3000], [9.8898, 0.3776], [9.8598, 0.4500], [9.8121, 0.5121], [9.7500, 0.5598], [9.6776, 0.5898], [9.6000, 0.6000], [9.5224, 0.5898], [9.4500, 0.5598], [9.3879, 0.5121], [9.3402, 0.4500], [9.3102, 0.3776], [9.3000, 0.3000], [9.3102, 0.2224], [9.3402, 0.1500], [9.3879, 0.0879], [9.4500, 0.0402], [9.5224, 0.0102], [9.6000, 0.0000], [9.6776, 0.0102], [9.7500, 0.0402], [9.8121, 0.0879], [9.8598, 0.1500], [9.8898, 0.2224]]
    z: [0.0, 0.6]
    color: [0.75, 0.3, 0.25, 1]
  - name: triangle
    type: polygon
    vertices: [[4.0, -1.6], [5.2, -1.6], [4.5, -0.45]]
    z: [0.0, 0.6]
    color: [0.3, 0.45, 0.7, 1]
  - name: quad
    type: polygon
    vertices: [[7.4, 1.6], [7.6, 0.5], [8.4, 0.6], [8.6, 1.6]]
    z: [0.0, 0.6]
    color: [0.3, 0.45, 0.7, 1]
vehicle:
  # the car's body: 0.7 m × 0.3 m, its frame at the rear axle, the front axle 0.5 m ahead
  geometry:
    - {type: box, size: [0.7, 0.3, 0.15], position: [0.25, 0, 0]}
  color: [0.9, 0.75, 0.1, 1]
start: {position: [0.6, 0.0], heading: 0.0}
goal: {position: [11.0, 0.0], heading: 0.0}
