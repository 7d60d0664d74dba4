# A drift-aware ODD for the MASS, beside the paper's (odd.yaml stays as it is). The paper's ODD
# sees only how many vessels are around and how soon the most urgent one could hit: faster,
# non-complying traffic looks like the design-time world until something fails (issue 23).
# This one also observes how fast the others close on the MASS and whether the vessels that
# must give way to it do, and its TTC bins put a precursor band (below 60 s, above the f1
# threshold of 30 s that ends a scene) apart from the rest, so that near misses are evidence
# before the first failure.
name: maritime-mass-drift
attributes:
  - name: density_a
    values: [none, low, high]
    bins: {observe: count_a, edges: [1, 4]}
  - name: density_b
    values: [none, low, high]
    bins: {observe: count_b, edges: [1, 4]}
  - name: closing
    values: [slow, medium, fast]
    bins: {observe: closing_kn, edges: [10, 20]}   # knots: fastest closing vessel in range
  - name: giveway
    values: [ignored, kept]
    bins: {observe: giveway_ok, edges: [0.5]}      # 0: a give-way vessel in range does not act
  - name: ttc
    values: [precursor, short, long]
    bins: {observe: ttc_s, edges: [60, 100]}       # < 60 s precursor (f1 is < 30 s), < 100 s short
exclude:                                           # with no vessel around nothing closes or fails
  - {density_a: none, density_b: none, ttc: precursor}
  - {density_a: none, density_b: none, ttc: short}
  - {density_a: none, density_b: none, closing: medium}
  - {density_a: none, density_b: none, closing: fast}
  - {density_a: none, density_b: none, giveway: ignored}
failures:
  f1: time to collision too short to react
  f2: near collision
out_of_odd:
  count_a: [0, 10]
  count_b: [0, 10]
