# ASAM OpenODD 1.0: the ODD 'maritime-mass', written by SAVE-ODD.
# METADATA.save_odd holds what OpenODD has no construct for (bins, failures).
TAXONOMY:
  density_a: [none, low, high]
  density_b: [none, low, high]
  ttc: [short, long]
  count_a: float
  count_b: float
  ttc_s: float
MODULES:
  maritime-mass:
    METADATA:
      name: maritime-mass
      save_odd:
        bins:
          density_a:
            observe: count_a
            edges: [1.0, 4.0]
          density_b:
            observe: count_b
            edges: [1.0, 4.0]
          ttc:
            observe: ttc_s
            edges: [100.0]
        failures: {f1: time to collision too short to react, f2: near collision}
    DESCRIPTION: The ODD 'maritime-mass', written by SAVE-ODD
    INCLUDE_AND:
      density_a: [none, low, high]
      density_b: [none, low, high]
      ttc: [short, long]
      count_a: '[0.0 .. 10.0]'
      count_b: '[0.0 .. 10.0]'
    EXCLUDE_OR: {maritime-mass.exclude_1: true}
  maritime-mass.exclude_1:
    INCLUDE_AND: {density_a: none, density_b: none, ttc: short}
