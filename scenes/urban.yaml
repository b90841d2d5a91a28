# City blocks with buildings of varied heights and a goal cylinder (thesis Fig. 4.5): 4 × 4 blocks
# of 8 m on a 14 m grid (6 m streets); heights drawn once with numpy's default_rng(45), written out here.
name: urban
description: fly a helicopter through city blocks into the goal cylinder with minimum fuel (thesis Fig. 4.5)
bounds: {lower: [-8, -8, 0], upper: [56, 56, 40]}
obstacles:
  - {name: ground, type: box, size: [64, 64, 0.2], position: [24, 24, -0.1], color: [0.35, 0.38, 0.35, 1]}
  - {name: building_00, type: box, size: [6.6, 7.3, 19.8], position: [7, 7, 9.9], color: [0.74, 0.74, 0.79, 1]}
  - {name: building_01, type: box, size: [7.3, 7.4, 18.2], position: [7, 21, 9.1], color: [0.68, 0.68, 0.73, 1]}
  - {name: building_02, type: box, size: [7.0, 6.9, 15.8], position: [7, 35, 7.9], color: [0.75, 0.75, 0.80, 1]}
  - {name: building_03, type: box, size: [6.6, 7.9, 23.4], position: [7, 49, 11.7], color: [0.64, 0.64, 0.69, 1]}
  - {name: building_10, type: box, size: [7.6, 6.9, 25.5], position: [21, 7, 12.75], color: [0.51, 0.51, 0.56, 1]}
  - {name: building_11, type: box, size: [5.4, 7.1, 7.3], position: [21, 21, 3.65], color: [0.51, 0.51, 0.56, 1]}
  - {name: building_12, type: box, size: [6.3, 6.1, 22.8], position: [21, 35, 11.4], color: [0.55, 0.55, 0.60, 1]}
  - {name: building_13, type: box, size: [5.4, 7.3, 8.6], position: [21, 49, 4.3], color: [0.55, 0.55, 0.60, 1]}
  - {name: building_20, type: box, size: [7.1, 6.6, 23.0], position: [35, 7, 11.5], color: [0.79, 0.79, 0.84, 1]}
  - {name: building_21, type: box, size: [5.1, 6.5, 15.0], position: [35, 21, 7.5], color: [0.56, 0.56, 0.61, 1]}
  - {name: building_22, type: box, size: [8.0, 6.1, 9.0], position: [35, 35, 4.5], color: [0.71, 0.71, 0.76, 1]}
  - {name: building_23, type: box, size: [5.0, 7.9, 11.0], position: [35, 49, 5.5], color: [0.72, 0.72, 0.77, 1]}
  - {name: building_30, type: box, size: [7.5, 6.0, 23.0], position: [49, 7, 11.5], color: [0.63, 0.63, 0.68, 1]}
  - {name: building_31, type: box, size: [7.6, 5.9, 15.0], position: [49, 21, 7.5], color: [0.6, 0.6, 0.65, 1]}
  - {name: building_32, type: box, size: [6.8, 6.6, 24.0], position: [49, 35, 12.0], color: [0.54, 0.54, 0.59, 1]}
  - {name: goal, type: cylinder, radius: 3.0, length: 8.0, position: [49, 49, 4.0], color: [0.1, 0.8, 0.2, 0.35], collide: false}
vehicle:
  geometry:
    - {type: box, size: [0.8, 0.25, 0.3]}
    - type: polygon
      vertices: [[0.6000, 0.0000], [0.5543, 0.2296], [0.4243, 0.4243], [0.2296, 0.5543], [0.0000, 0.6000], [-0.2296, 0.5543], [-0.4243, 0.4243], [-0.5543, 0.2296], [-0.6000, 0.0000], [-0.5543, -0.2296], [-0.4243, -0.4243], [-0.2296, -0.5543], [-0.0000, -0.6000], [0.2296, -0.5543], [0.4243, -0.4243], [0.5543, -0.2296]]
      z: [0.18, 0.22]
  color: [0.85, 0.2, 0.1, 1.0]
start: {position: [-4, -4, 3], velocity: [0, 0, 0, 0, 0, 0]}
goal: {position: [49, 49, 4], velocity: [0, 0, 0, 0, 0, 0]}
