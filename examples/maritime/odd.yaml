# The paper's ODD for the autonomous surface ship (MASS): how many crewed vessels of type A
# (large, slow to turn) and type B (small, fast) are within perception range, and the time to
# collision with the most urgent of them.
name: maritime-mass
attributes:
  - name: density_a
    values: [none, low, high]
    bins: {observe: count_a, edges: [1, 4]}   # count_a < 1 -> none, 1 <= x < 4 -> low, >= 4 -> high
  - name: density_b
    values: [none, low, high]
    bins: {observe: count_b, edges: [1, 4]}
  - name: ttc
    values: [short, long]
    bins: {observe: ttc_s, edges: [100]}      # seconds; no vessel on a collision course -> long
exclude:                                      # with no vessel around, no collision can be near
  - {density_a: none, density_b: none, ttc: short}
failures:
  f1: time to collision too short to react
  f2: near collision
out_of_odd:                                   # observation ranges the ODD was designed for
  count_a: [0, 10]
  count_b: [0, 10]
