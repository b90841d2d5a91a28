# A field of buoys across the boat's way in boat-wind's scenario 1 (to (12, 6) from the origin):
# round buoys as spheres centred on the water line, planar. SceneGraph's sphere–box distance is exact
# (a point against a box), so the hull's clearance is the disk–rectangle distance in the plane; a box
# against a polygon prism goes through FCL's GJK, which misjudges near-parallel faces.
name: buoys
description: buoys between the boat and its goal (boat-wind --scene buoys)
planar: true
plane_height: 0.0
bounds: {lower: [-2, -3], upper: [14, 9]}
obstacles:
  - {name: buoy_1, type: sphere, radius: 0.6, position: [3.0, 1.4, 0.0], color: [0.95, 0.45, 0.1, 1]}
  - {name: buoy_2, type: sphere, radius: 0.7, position: [6.0, 3.1, 0.0], color: [0.95, 0.45, 0.1, 1]}
  - {name: buoy_3, type: sphere, radius: 0.5, position: [8.5, 4.0, 0.0], color: [0.95, 0.45, 0.1, 1]}
  - {name: buoy_4, type: sphere, radius: 0.5, position: [5.0, 0.2, 0.0], color: [0.95, 0.45, 0.1, 1]}
  - {name: buoy_5, type: sphere, radius: 0.6, position: [9.5, 6.5, 0.0], color: [0.95, 0.45, 0.1, 1]}
vehicle:
  geometry:
    - {type: box, size: [1.2, 0.5, 0.2]}
  color: [0.85, 0.85, 0.9, 1]
start: {position: [0, 0], heading: 0.0, velocity: [0, 0, 0]}
goal: {position: [12, 6], heading: 0.0, velocity: [0, 0, 0]}
