# The Π-shaped parking structure of thesis Fig. 4.6: three walls, open towards the south; the car must
# park inside it. Planar.
name: parking
description: park a car inside a Π-shaped structure (thesis Fig. 4.6)
planar: true
plane_height: 0.1
bounds: {lower: [0, 0], upper: [16, 10]}
obstacles:
  - {name: west, type: box, size: [0.3, 2.4, 1.0], position: [11.35, 6.6, 0.5]}
  - {name: east, type: box, size: [0.3, 2.4, 1.0], position: [12.65, 6.6, 0.5]}
  - {name: north, type: box, size: [1.6, 0.3, 1.0], position: [12.0, 7.95, 0.5]}
  - {name: kerb, type: box, size: [6.0, 0.3, 0.3], position: [5.0, 4.0, 0.15]}
  - {name: pillar, type: cylinder, radius: 0.4, length: 1.0, position: [8.5, 7.0, 0.5]}
  - {name: bay, type: box, size: [1.0, 1.6, 0.02], position: [12.0, 6.6, 0.0], color: [0.1, 0.8, 0.2, 0.5], collide: false}
vehicle:
  geometry:
    - {type: box, size: [0.7, 0.3, 0.15], position: [0.25, 0, 0]}
  color: [0.9, 0.75, 0.1, 1]
start: {position: [2.0, 2.0], heading: 0.0}
goal: {position: [12.0, 6.3], heading: 1.5707963267948966}
