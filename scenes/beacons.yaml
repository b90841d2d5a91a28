# Thesis Fig. 4.12: a helicopter without GPS, which measures its position from static beacons, crosses
# a ridge. The straight route goes through a narrow gap far from every beacon; a longer one through a
# wide gap along a line of beacons. The height grid is generated deterministically by
# dgmc_drake.geometry.terrain.beacon_heights (python -m dgmc_drake.geometry.terrain rewrites it).
name: beacons
description: a helicopter localising from beacons crosses a ridge through a narrow or a wide gap (thesis Fig. 4.12)
bounds: {lower: [0, -20, 0], upper: [60, 20, 12]}
obstacles:
  - name: terrain
    type: heightmap
    heights: beacon_heights.csv
    resolution: 2.0
    origin: [0, -20]
    base: -2.0
    color: [0.55, 0.47, 0.36, 1.0]
vehicle:
  # the canyon's helicopter: fuselage and rotor disk (a 16-gon)
  geometry:
    - {type: box, size: [0.8, 0.25, 0.3]}
    - type: polygon
      vertices: [[0.6000, 0.0000], [0.5543, 0.2296], [0.4243, 0.4243], [0.2296, 0.5543], [0.0000, 0.6000], [-0.2296, 0.5543], [-0.4243, 0.4243], [-0.5543, 0.2296], [-0.6000, 0.0000], [-0.5543, -0.2296], [-0.4243, -0.4243], [-0.2296, -0.5543], [-0.0000, -0.6000], [0.2296, -0.5543], [0.4243, -0.4243], [0.5543, -0.2296]]
      z: [0.18, 0.22]
  color: [0.85, 0.2, 0.1, 1.0]
start: {position: [4, 0, 4], velocity: [0, 0, 0, 0, 0, 0]}
goal: {position: [56, 0, 4], velocity: [0, 0, 0, 0, 0, 0]}
beacons:
  - {position: [6, 4, 1], range: 10, noise: 0.05, noise_slope: 0.02}
  - {position: [18, 13, 1], range: 10, noise: 0.05, noise_slope: 0.02}
  - {position: [30, 13, 1], range: 10, noise: 0.05, noise_slope: 0.02}
  - {position: [42, 13, 1], range: 10, noise: 0.05, noise_slope: 0.02}
  - {position: [54, 4, 1], range: 10, noise: 0.05, noise_slope: 0.02}
