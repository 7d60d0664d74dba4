# Deployment scenario of the driving case study: the pre-deployment highway (scenario.yaml), then
# out-of-ODD drift from 10 s on in every episode. highway-env's highway-v0, three lanes, the ego
# (an IDM/MOBIL controller, the design) among 15 IDM/MOBIL vehicles, seeded scenes.
# Units: metres, seconds, m/s, Hz. See docs/driving.md for the frequency and traffic choice.
domain: driving
name: deployment
odd: odd.yaml                 # relative to this file
seed: 1
time_step_s: 1.0              # the policy period: one trace step, the unit of F<=k
horizon_s: 40                 # one episode = 40 simulated seconds
simulation_frequency: 5       # Hz: 5 frames per step (highway-fast-v0's; highway-v0 uses 15)
lanes: 3
vehicles_count: 15            # highway-v0 uses 50, highway-fast-v0 20: cost grows ~quadratically
vehicles_density: 1.0
traffic:                      # the other vehicles (highway-env IDMVehicle, styled per scene)
  speed_ms: [20, 26]          # initial and desired speed, drawn per vehicle
  time_gap_s: 1.5
  accel_ms2: 3.0
  decel_ms2: 5.0
  politeness: 0.0
  lane_change_gain_ms2: 0.2
thresholds:
  headway_s: 1.0              # f1: time headway to the leader below one second
  perception_m: 60            # vehicles counted within 60 m ahead or behind
mitigation:
  larger_gap_s: 1.0           # larger-gap: desired time gap + 1 s
  slow_down_ms: 5.0           # slow-down: desired speed - 5 m/s
perturbations:                # from at_s seconds of simulated time on (and in every new scene)
  # Chosen before any deployment run, out of the ODD's assumptions (odd.yaml, scenario.yaml):
  # design-time traffic has at most 6 vehicles in range, moves at 20-26 m/s and is calm. Six
  # more vehicles double the count around the ego (up to 12, the out_of_odd limit); desired
  # speeds 1.2 x [20, 26] = 24-31 m/s; half the drivers aggressive (0.3 s gaps, cut-ins
  # imposing 9 m/s² of braking), a behaviour no design-time scene had. As in the maritime
  # case study, the observations mostly stay classifiable so that the runtime loop learns.
  - {name: traffic, factor: 6, at_s: 10}
  - {name: faster, factor: 1.2, at_s: 10}
  - {name: aggressive, factor: 0.5, at_s: 10}
# The CLI adds more with --perturb NAME:FACTOR@TIME, e.g. --perturb noise:0.3@20
properties:                   # the case study's requirements (save-odd design / deploy check them)
  # One step is one policy step (1 s), so "F<=10" is "within ten seconds". Bounds from the
  # measured values of 8 designs (save-odd design scenario.yaml --controllers 8 --episodes 16,
  # docs/driving.md): max over situations of P(F<=10 "f1") 0.033-0.037 for the four designs
  # without a failure in their traces (the prior, in rarely visited situations), 0.063-0.066 for
  # the four with one or two f1; of P(F<=10 "f2") 0.033-0.039 (no collision in any). In the ODD
  # both failures are rare; the bounds sit between the two groups.
  - P<=0.05 [ F<=10 "f1" ]    # f1: headway below 1 s within ten seconds
  - P<=0.04 [ F<=10 "f2" ]    # f2: collision within ten seconds
