# sim_track.yaml with the box's marker replaced by its top front corner, tracked XVision-style
# from approximate starting pixels (the two edges of the front face meeting there).
name: sim_track_corner
resources:
  world: { type: sim.world, params: { seed: 1, calibration_error: none } }
stages:
  cameras:     { type: sim.stereo_camera, params: { world: world, noise_sigma: 2.0, antialias: 6 } }
  script:      { type: sim.joint_script, in: { images: cameras.images }, params: { segment_s: 1.5 } }
  hand:        { type: sim.hand, in: { command: script.command }, params: { world: world } }
  tip:         { type: vision.threshold, in: { images: cameras.images },
                 params: { feature: fingertip, intensity_min: 241, intensity_max: 255, threshold_fraction: 0.8, min_area_px: 20, centre: rim_fit } }
  marker:      { type: vision.corner_tracker, in: { images: cameras.images },
                 params: { feature: object_corner, initial_px: [278, 255, 275, 253] } }
  features:    { type: vision.merge, in: { in0: tip.features, in1: marker.features } }
  undistort:   { type: geometry.undistort, in: { features: features.features }, params: { rig: world } }
  triangulate: { type: geometry.triangulate_midpoint, in: { features: undistort.features }, params: { rig: world } }
  errors:      { type: eval.tracking_error, in: { truth: cameras.truth, features: features.features, points: triangulate.points } }
run: { frames: 360, max_in_flight: 1, clock: simulated, rate_hz: 60 }
