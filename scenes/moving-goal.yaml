# A goal that moves on a known trajectory (thesis Fig. 4.7): it starts in the lower right at t = 0 and
# heads north round the obstacles, leaving the area at t = 100 s; the vehicle starts in the lower left.
# Planar. The target is display-only (collide: false); its waypoints are the goal's trajectory.
name: moving-goal
description: reach a goal moving north round obstacles in minimum time (thesis Fig. 4.7)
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
  - name: target
    type: cylinder
    radius: 0.5
    length: 0.4
    position: [36, 2, 0.2]
    collide: false
    color: [0.1, 0.8, 0.2, 0.8]
    waypoints:
      time: [0, 25, 45, 60, 80, 100]
      position: [[36, 2, 0.2], [36, 12, 0.2], [24, 15, 0.2], [24, 28, 0.2], [22, 36, 0.2], [22, 40, 0.2]]
vehicle:
  geometry:
    - {type: sphere, radius: 0.3}
  color: [0.9, 0.75, 0.1, 1]
start: {position: [2, 2], heading: 0.0}
