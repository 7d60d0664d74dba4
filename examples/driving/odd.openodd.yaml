# ASAM OpenODD 1.0: the ODD 'driving-highway', written by SAVE-ODD.
# METADATA.save_odd holds what OpenODD has no construct for (bins, failures).
TAXONOMY:
  density: [light, medium, heavy]
  headway: [close, normal]
  ttc: [short, long]
  lane: [left, middle, right]
  vehicles: float
  headway_s: float
  ttc_s: float
  lane_index: float
  traffic_speed_ms: float
MODULES:
  driving-highway:
    METADATA:
      name: driving-highway
      save_odd:
        bins:
          density:
            observe: vehicles
            edges: [3.0, 5.0]
          headway:
            observe: headway_s
            edges: [1.5]
          ttc:
            observe: ttc_s
            edges: [10.0]
          lane:
            observe: lane_index
            edges: [1.0, 2.0]
        failures: {f1: time headway below the reaction threshold (thresholds.headway_s), f2: collision
            (highway-env's crash of the ego)}
    DESCRIPTION: The ODD 'driving-highway', written by SAVE-ODD
    INCLUDE_AND:
      density: [light, medium, heavy]
      headway: [close, normal]
      ttc: [short, long]
      lane: [left, middle, right]
      vehicles: '[0.0 .. 12.0]'
      traffic_speed_ms: '[0.0 .. 30.0]'
