# scenario.yaml with the drift-aware ODD (odd-drift.yaml) instead of the paper's: campaign P' of
# docs/campaigns.md. Everything else is the same scene.
# Pre-deployment scenario of the maritime case study: the MASS travels between random goals in
# a 6 km x 6 km sea area among crewed vessels of type A (large, slow to turn) and B (small, fast).
# Units: metres, seconds, m/s, degrees. Ranges [low, high] are drawn uniformly per vessel.
name: pre-deployment-drift-odd
odd: odd-drift.yaml           # the drift-aware ODD (the paper's is odd.yaml)
seed: 0
time_step_s: 1.0
horizon_s: 600                # one episode = 10 simulated minutes
world_m: 6000                 # side of the square sea area, centred on (0, 0)
spawn_clearance_m: 600        # no vessel (re)appears closer than this to the MASS
mass:
  length_m: 30
  max_speed_ms: 6.0
  cruise_speed_ms: 5.0
  turn_rate_dps: 5.0
  accel_ms2: 0.15
  max_decel_ms2: 0.4          # full astern (crash stop)
  perception_m: 1500          # vessels counted in count_a / count_b
  repulsion_range_m: 800      # potential field reach (beyond the hulls)
  lookahead_s: 60             # repel from where a vessel will be within this time
  goal_tolerance_m: 150
vessels:
  A:                          # large, slow to turn
    count: 8
    length_m: [120, 300]
    max_speed_ms: [4.0, 7.0]
    cruise_fraction: [0.6, 0.9]
    turn_rate_dps: [0.5, 1.5]
    perception_m: [2000, 3000]
    accel_ms2: 0.05
    give_way_turn_deg: 20     # alters a little to starboard...
    give_way_slowdown: 0.6    # ...and slows
    risk_dcpa_m: 400
    risk_tcpa_s: 400
    emergency_tcpa_s: 60
  B:                          # small, fast
    count: 10
    length_m: [8, 30]
    max_speed_ms: [6.0, 12.0]
    cruise_fraction: [0.5, 0.9]
    turn_rate_dps: [3.0, 8.0]
    perception_m: [800, 1500]
    accel_ms2: 0.3
    give_way_turn_deg: 35     # alters boldly to starboard
    give_way_slowdown: 1.0
    risk_dcpa_m: 200
    risk_tcpa_s: 200
    emergency_tcpa_s: 30
thresholds:
  reaction_time_s: 30         # f1: time to collision below this
  near_collision_m: 90        # f2: hull-to-hull separation below this
  collision_margin_m: 50      # TTC counts the hulls touching plus this margin
  crash_stop_ttc_s: 60        # a crash-stop design goes full astern below this TTC
perturbations: []             # none before deployment; see deployment.yaml
properties:                   # the case study's requirements (save-odd design / deploy check them)
  # One step is one second here and the trace learner counts ticks, so "F<=120" is "within two
  # minutes". The authors' P<0.99 [ F<50 "f1" ] / P<0.95 [ F<50 "f2" ] were made for models
  # where one step is one situation change; here no situation of any design comes near them
  # (max P(f1 within 50 s) ~ 0.3). Bounds from the measured values of 12 designs (weights
  # uniform in [0, 3], 32 episodes each, docs/maritime.md): max over situations of
  # P(F<=120 "f1") 0.08-0.29 (median 0.14), of P(F<=120 "f2") 0.08-0.13 (median 0.10).
  - P<=0.15 [ F<=120 "f1" ]   # f1: TTC below the reaction time within two minutes
  - P<=0.1 [ F<=120 "f2" ]    # f2: near collision within two minutes
