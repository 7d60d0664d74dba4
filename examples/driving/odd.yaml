# The ODD of the driving case study (highway-env's highway, docs/driving.md): how many vehicles
# the ego perceives around it, the time headway and time to collision to the leader in its lane,
# and the lane it drives in. One step is one policy step (time_step_s in the scenario).
name: driving-highway
attributes:
  - name: density
    values: [light, medium, heavy]
    bins: {observe: vehicles, edges: [3, 5]}     # vehicles within perception range: <3, 3-4, >=5
  - name: headway
    values: [close, normal]
    bins: {observe: headway_s, edges: [1.5]}     # seconds to the leader's rear bumper (inf: none)
  - name: ttc
    values: [short, long]
    bins: {observe: ttc_s, edges: [10]}          # seconds to collision with the leader (inf: not closing)
  - name: lane
    values: [left, middle, right]
    bins: {observe: lane_index, edges: [1, 2]}   # lane 0 is the leftmost of three
failures:
  f1: time headway below the reaction threshold (thresholds.headway_s)
  f2: collision (highway-env's crash of the ego)
out_of_odd:                                      # observations the ODD can classify at all
  vehicles: [0, 12]                              # design-time traffic shows at most 6 in range
  traffic_speed_ms: [0, 30]                      # mean speed of the vehicles in range (the limit)
