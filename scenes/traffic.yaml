# Traffic (thesis Sec. 1.2: a car "moving optimally while avoiding other cars that move on known
# trajectories"): an east-west road crossed by a north-south one. Our car drives east from rest to
# rest; a car crosses the junction northwards, another drives slowly east ahead of us in our lane, a
# third comes the other way in the far lane; two cars are parked on the kerb. Planar; the moving cars'
# waypoints are their centres over time (linear in between, held after the last).
name: traffic
description: a car crosses a junction among cars on known trajectories (thesis Sec. 1.2)
planar: true
plane_height: 0.1
bounds: {lower: [0, -4], upper: [16, 4]}
obstacles:
  - {name: kerb_south, type: box, size: [16, 0.2, 0.2], position: [8, -1.3, 0.1], color: [0.6, 0.6, 0.6, 1]}
  - {name: kerb_north, type: box, size: [16, 0.2, 0.2], position: [8, 1.3, 0.1], color: [0.6, 0.6, 0.6, 1]}
  - {name: parked_1, type: box, size: [0.7, 0.3, 0.3], position: [3.2, -0.95, 0.15], color: [0.3, 0.3, 0.8, 1]}
  - {name: parked_2, type: box, size: [0.7, 0.3, 0.3], position: [11.5, -0.95, 0.15], color: [0.3, 0.3, 0.8, 1]}
  - name: crossing
    type: box
    size: [0.3, 0.7, 0.3]
    color: [0.8, 0.2, 0.2, 1]
    waypoints: {time: [0, 12], position: [[8.0, -4.0, 0.15], [8.0, 4.0, 0.15]]}
  - name: slow
    type: box
    size: [0.7, 0.3, 0.3]
    color: [0.8, 0.5, 0.1, 1]
    waypoints: {time: [0, 12], position: [[2.0, -0.45, 0.15], [8.0, -0.45, 0.15]]}
  - name: oncoming
    type: box
    size: [0.7, 0.3, 0.3]
    color: [0.2, 0.6, 0.2, 1]
    waypoints: {time: [0, 12], position: [[15.5, 0.45, 0.15], [1.5, 0.45, 0.15]]}
vehicle:
  geometry:
    - {type: box, size: [0.7, 0.3, 0.15], position: [0.25, 0, 0]}
  color: [0.9, 0.75, 0.1, 1]
start: {position: [0.2, -0.45], heading: 0.0}
goal: {position: [14.5, -0.45], heading: 0.0}
