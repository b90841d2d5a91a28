# The canyon of thesis Fig. 2.5: a meandering canyon 60 m long with steep walls and a tall mountain
# (22 m) in its middle. The height grid is generated deterministically by
# dgmc_drake.geometry.terrain.canyon_heights (python -m dgmc_drake.geometry.terrain rewrites it).
name: canyon
description: a helicopter flies through a canyon around the mountain in its middle (thesis Sec. 2.10.2)
bounds: {lower: [0, -24, -2], upper: [60, 24, 30]}
obstacles:
  - name: terrain
    type: heightmap
    heights: canyon_heights.csv
    resolution: 2.0
    origin: [0, -24]
    base: -3.0
    color: [0.55, 0.47, 0.36, 1.0]
vehicle:
  # the helicopter's fuselage and its main rotor disk (rotor hub d_t = 0.2 m above the centre of mass),
  # the disk as a 16-gon: polytope pairs get exact distances from SceneGraph, a cylinder's curved rim
  # ~1e-6 noise
  geometry:
    - {type: box, size: [0.8, 0.25, 0.3]}
    - type: polygon
      vertices: [[0.6000, 0.0000], [0.5543, 0.2296], [0.4243, 0.4243], [0.2296, 0.5543], [0.0000, 0.6000], [-0.2296, 0.5543], [-0.4243, 0.4243], [-0.5543, 0.2296], [-0.6000, 0.0000], [-0.5543, -0.2296], [-0.4243, -0.4243], [-0.2296, -0.5543], [-0.0000, -0.6000], [0.2296, -0.5543], [0.4243, -0.4243], [0.5543, -0.2296]]
      z: [0.18, 0.22]
  color: [0.85, 0.2, 0.1, 1.0]
start: {position: [4, 1.6, 4], velocity: [0, 0, 0, 0, 0, 0]}
goal: {position: [56, -1.6, 4], velocity: [0, 0, 0, 0, 0, 0]}
# one way around the mountain for the initial guess: through the northern passage
guide: [[30, 11, 4.5]]
