# Imazu (1987) encounter problem 9 (2 target ships), in the NTNU colav-simulator
# scenario format. Start positions, speeds and routes as set out in colav-simulator's
# scenarios/imazu_cases (MIT licence); each ship starts on its route's bearing.
# Written by save-odd (see README.md). Frame: metres north/east of own ship's start; m/s; degrees.
name: "imazu09"
t_start: 0.0
t_end: 2000.0
ship_list:
  - csog_state: [0.0, 0.0, 10.0, 0.0]
    waypoints: [[0.0, 15060.0], [0.0, 0.0]]
    speed_plan: [10.0, 10.0]
    id: 0
    mmsi: 100
    length: 30.0
  - csog_state: [7060.0, 7000.0, 10.0, 270.0]
    waypoints: [[7060.0, 7060.0], [7000.0, -7000.0]]
    speed_plan: [10.0, 10.0]
    id: 1
    mmsi: 101
    length: 30.0
  - csog_state: [810.0, 2950.0, 10.0, 334.5]
    waypoints: [[810.0, 12560.0], [2950.0, -2650.0]]
    speed_plan: [10.0, 10.0]
    id: 2
    mmsi: 102
    length: 30.0
