# DNV's 55 baseline traffic situations as a scenario, as imazu-study.yaml does for Imazu's
# problems (docs/trials.md): the cases are played in turn with the MASS in own ship's slot; a
# trace episode of horizon_s seconds starts at case e mod 55 and goes on with the next case
# when one ends or fails. Units: metres, seconds, m/s.
domain: maritime
name: dnv-study
odd: odd.yaml                 # the paper's ODD (relative to this file)
time_step_s: 1.0
horizon_s: 2700               # the cases' own horizon (1.5 x own ship's route time)
encounters:
  - encounters/dnv_baseline_*.json  # relative to this file
mass:                         # scenario.yaml's MASS, as `save-odd trial --scenario` uses it
  length_m: 30
  max_speed_ms: 6.0
  cruise_speed_ms: 5.0
  turn_rate_dps: 5.0
  accel_ms2: 0.15
  max_decel_ms2: 0.4
  perception_m: 1500
  repulsion_range_m: 800
  lookahead_s: 60
  goal_tolerance_m: 150
thresholds:                   # scenario.yaml's
  reaction_time_s: 30
  near_collision_m: 90
  collision_margin_m: 50
  crash_stop_ttc_s: 60
properties:                   # scenario.yaml's requirements
  - P<=0.15 [ F<=120 "f1" ]
  - P<=0.1 [ F<=120 "f2" ]
