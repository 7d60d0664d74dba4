# The toy domain's ODD: a walker on 0..10, its position in three bands.
name: toy-walk
attributes:
  - name: band
    values: [low, mid, high]
    bins: {observe: x, edges: [3, 7]}
failures:
  f1: reached the bottom
  f2: reached the top
out_of_odd:
  x: [0, 10]
