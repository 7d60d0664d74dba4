# Imazu's 22 encounter problems as a scenario: the design study, `simulate` and RQ1 run on them
# (docs/trials.md). Instead of random traffic (`vessels:`), the cases listed under
# `encounters:` are played in turn with the MASS in own ship's slot (cruising at own ship's
# speed in each file); a trace episode of horizon_s seconds starts at case e mod 22 and goes on
# with the next case when one ends or fails. Units: metres, seconds, m/s.
domain: maritime
name: imazu-study
odd: odd.yaml                 # the paper's ODD (relative to this file)
time_step_s: 1.0
horizon_s: 2000               # the cases' own t_end (a case that ends sooner hands on to the next)
encounters:
  - encounters/imazu*.yaml    # relative to this file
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
