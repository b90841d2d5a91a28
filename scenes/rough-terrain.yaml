# A rough terrain patch for a small quadruped (thesis Sec. 5.3.1.3, Fig. 5.3): rocks and a step on a
# bumpy floor, 3 m × 1.2 m at 4 cm resolution. The height grid is generated deterministically by
# dgmc_drake.geometry.terrain.rough_terrain_heights.
name: rough-terrain
description: a rough terrain patch for a quadruped's statically stable crossing (thesis Sec. 5.3.1.3)
bounds: {lower: [0, -0.6, -0.05], upper: [3, 0.6, 0.4]}
obstacles:
  - name: terrain
    type: heightmap
    heights: rough_terrain_heights.csv
    resolution: 0.04
    origin: [0, -0.6]
    base: -0.05
    color: [0.45, 0.4, 0.33, 1.0]
start: {position: [0.3, 0.0, 0.15]}
goal: {position: [2.7, 0.0, 0.2]}
