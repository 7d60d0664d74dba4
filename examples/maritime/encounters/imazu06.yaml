# Imazu (1987) encounter problem 6 (2 target ships), in the NTNU colav-simulator
# scenario format. Start positions, speeds and routes as set out in colav-simulator's
# scenarios/imazu_cases (MIT licence); each ship starts on its route's bearing.
# Written by save-odd (see README.md). Frame: metres north/east of own ship's start; m/s; degrees.
name: "imazu06"
t_start: 0.0
t_end: 2000.0
ship_list:
  - csog_state: [0.0, 0.0, 10.0, 0.0]
    waypoints: [[0.0, 15060.0], [0.0, 0.0]]
    speed_plan: [10.0, 10.0]
    id: 0
    mmsi: 100
    length: 30.0
  - csog_state: [2560.0, 5000.0, 10.0, 309.0]
    waypoints: [[2560.0, 11060.0], [5000.0, -5500.0]]
    speed_plan: [10.0, 10.0]
    id: 1
    mmsi: 101
    length: 30.0
  - csog_state: [860.0, 2700.0, 10.0, 335.2]
    waypoints: [[860.0, 12560.0], [2700.0, -2700.0]]
    speed_plan: [10.0, 10.0]
    id: 2
    mmsi: 102
    length: 30.0
