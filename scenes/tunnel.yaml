# A car travelling in a tunnel (thesis Fig. 5.1): a corridor between two walls with disk and polygon
# obstacles inside; planar (x, y, heading), the car's body at 0.1 m above the floor. The disks are
# spheres centred on that plane: SceneGraph's sphere–box distance is exact (a point against a box), so
# the car's clearance is the disk–rectangle distance in the plane, and smooth. As 24-gon prisms their
# box–polygon distance has a kink wherever the car's side lies parallel to an edge, which is where an
# optimum skirting a disk comes to rest and SNOPT cannot certify it; as cylinders their distance is a
# GJK approximation (tests/test_geometry.py; docs/homotopy.md).
name: tunnel
description: a car drives through a tunnel past disk and polygon obstacles (thesis Fig. 5.1)
planar: true
plane_height: 0.1
bounds: {lower: [0, -1.6], upper: [12, 1.6]}
obstacles:
  - {name: wall_south, type: box, size: [12.0, 0.4, 0.6], position: [6.0, -1.8, 0.3], color: [0.5, 0.5, 0.55, 1]}
  - {name: wall_north, type: box, size: [12.0, 0.4, 0.6], position: [6.0, 1.8, 0.3], color: [0.5, 0.5, 0.55, 1]}
  - {name: disk_1, type: sphere, radius: 0.35, position: [2.8, 0.25, 0.1], color: [0.75, 0.3, 0.25, 1]}
  - {name: disk_2, type: sphere, radius: 0.4, position: [6.2, -0.3, 0.1], color: [0.75, 0.3, 0.25, 1]}
  - {name: disk_3, type: sphere, radius: 0.3, position: [9.6, 0.3, 0.1], color: [0.75, 0.3, 0.25, 1]}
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
  # the car's body: 0.7 m × 0.3 m, its frame at the rear axle, the front axle 0.5 m ahead; 0.4 m tall,
  # taller than wide, so that a disk's centre inside it is pushed out sideways (a sphere's signed distance
  # inside a box is to its nearest face, and at 0.15 m tall that was the roof, whose normal is vertical)
  geometry:
    - {type: box, size: [0.7, 0.3, 0.4], position: [0.25, 0, 0]}
  color: [0.9, 0.75, 0.1, 1]
start: {position: [0.6, 0.0], heading: 0.0}
goal: {position: [11.0, 0.0], heading: 0.0}
