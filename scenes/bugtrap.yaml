# The bug trap of thesis Fig. 4.1: a trap open away from the start, with lips bent inwards; start in the
# lower-left corner, goal inside the trap. Planar.
name: bugtrap
description: reach a goal inside a bug trap from the lower-left corner (thesis Fig. 4.1)
planar: true
plane_height: 0.1
bounds: {lower: [0, 0], upper: [20, 20]}
obstacles:
  - {name: back, type: box, size: [0.5, 8.0, 1.0], position: [8.25, 12.0, 0.5]}
  - {name: top, type: box, size: [7.0, 0.5, 1.0], position: [11.5, 15.75, 0.5]}
  - {name: bottom, type: box, size: [7.0, 0.5, 1.0], position: [11.5, 8.25, 0.5]}
  - {name: lip_top, type: box, size: [0.5, 2.6, 1.0], position: [14.75, 14.2, 0.5]}
  - {name: lip_bottom, type: box, size: [0.5, 2.6, 1.0], position: [14.75, 9.8, 0.5]}
  - {name: goal, type: cylinder, radius: 0.6, length: 0.05, position: [11.0, 12.0, 0.0], color: [0.1, 0.8, 0.2, 0.6], collide: false}
vehicle:
  geometry:
    - {type: box, size: [0.7, 0.3, 0.15], position: [0.25, 0, 0]}
  color: [0.9, 0.75, 0.1, 1]
start: {position: [1.5, 1.5], heading: 0.0}
goal: {position: [11.0, 12.0], heading: 0.0}
