# Perception against ground truth: the simulated cameras watch the finger move (scripted) past
# the box; thresholding finds the fingertip ball and the box's marker; the model-based chain
# undistorts and triangulates them through the believed rig; the evaluation compares each step
# with the truth. Swap `tip`/`marker` for vision.colour_segment or vision.corner_tracker
# (sim_track_colour.yaml, sim_track_corner.yaml) and compare.
name: sim_track
resources:
  world: { type: sim.world, params: { seed: 1, calibration_error: none } }
stages:
  cameras:     { type: sim.stereo_camera, params: { world: world, noise_sigma: 2.0, antialias: 6 } }
  script:      { type: sim.joint_script, in: { images: cameras.images }, params: { segment_s: 1.5 } }
  hand:        { type: sim.hand, in: { command: script.command }, params: { world: world } }
  tip:         { type: vision.threshold, in: { images: cameras.images },
                 params: { feature: fingertip, intensity_min: 241, intensity_max: 255, threshold_fraction: 0.8, min_area_px: 20, centre: rim_fit } }
  marker:      { type: vision.threshold, in: { images: cameras.images },
                 params: { feature: object_marker, intensity_min: 215, intensity_max: 240, min_area_px: 20, centre: moments } }
  features:    { type: vision.merge, in: { in0: tip.features, in1: marker.features } }
  undistort:   { type: geometry.undistort, in: { features: features.features }, params: { rig: world } }
  triangulate: { type: geometry.triangulate_midpoint, in: { features: undistort.features }, params: { rig: world } }
  errors:      { type: eval.tracking_error, in: { truth: cameras.truth, features: features.features, points: triangulate.points } }
run: { frames: 360, max_in_flight: 1, clock: simulated, rate_hz: 60 }
