# Imazu (1987) encounter problem 22 (3 target ships), in the NTNU colav-simulator
# scenario format. Start positions, speeds and routes as set out in colav-simulator's
# scenarios/imazu_cases (MIT licence); each ship starts on its route's bearing.
# Written by save-odd (see README.md). Frame: metres north/east of own ship's start; m/s; degrees.
name: "imazu22"
t_start: 0.0
t_end: 2000.0
ship_list:
  - csog_state: [0.0, 0.0, 10.0, 0.0]
    waypoints: [[0.0, 14700.0], [0.0, 0.0]]
    speed_plan: [10.0, 10.0]
    id: 0
    mmsi: 100
    length: 30.0
  - csog_state: [2200.0, 5000.0, 10.0, 309.0]
    waypoints: [[2200.0, 10700.0], [5000.0, -5500.0]]
    speed_plan: [10.0, 10.0]
    id: 1
    mmsi: 101
    length: 30.0
  - csog_state: [1700.0, 0.0, 5.0, 0.0]
    waypoints: [[1700.0, 8700.0], [0.0, 0.0]]
    speed_plan: [5.0, 5.0]
    id: 2
    mmsi: 102
    length: 30.0
  - csog_state: [5700.0, 6400.0, 10.0, 275.0]
    waypoints: [[5700.0, 6700.0], [6400.0, -5000.0]]
    speed_plan: [10.0, 10.0]
    id: 3
    mmsi: 103
    length: 30.0
