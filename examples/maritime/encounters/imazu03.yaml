# Imazu (1987) encounter problem 3 (1 target ship), in the NTNU colav-simulator
# scenario format. Start positions, speeds and routes as set out in colav-simulator's
# scenarios/imazu_cases (MIT licence); each ship starts on its route's bearing.
# Written by save-odd (see README.md). Frame: metres north/east of own ship's start; m/s; degrees.
name: "imazu03"
t_start: 0.0
t_end: 2000.0
ship_list:
  - csog_state: [0.0, 0.0, 10.0, 0.0]
    waypoints: [[0.0, 15060.0], [0.0, 0.0]]
    speed_plan: [10.0, 10.0]
    id: 0
    mmsi: 100
    length: 30.0
  - csog_state: [2060.0, 0.0, 5.0, 0.0]
    waypoints: [[2060.0, 9060.0], [0.0, 0.0]]
    speed_plan: [5.0, 5.0]
    id: 1
    mmsi: 101
    length: 30.0
