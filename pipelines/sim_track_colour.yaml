# sim_track.yaml with colour segmentation instead of intensity thresholding: the cameras render
# BGR, the red fingertip ball and the green box marker are found by their HSV ranges.
name: sim_track_colour
resources:
  world: { type: sim.world, params: { seed: 1, calibration_error: none } }
stages:
  cameras:     { type: sim.stereo_camera, params: { world: world, noise_sigma: 2.0, antialias: 6, mode: bgr } }
  script:      { type: sim.joint_script, in: { images: cameras.images }, params: { segment_s: 1.5 } }
  hand:        { type: sim.hand, in: { command: script.command }, params: { world: world } }
  tip:         { type: vision.colour_segment, in: { images: cameras.images },
                 params: { feature: fingertip, hue_min: 170, hue_max: 10, saturation_min: 120, min_area_px: 20, centre: rim_fit } }
  marker:      { type: vision.colour_segment, in: { images: cameras.images },
                 params: { feature: object_marker, hue_min: 50, hue_max: 70, saturation_min: 120, min_area_px: 20, centre: moments } }
  features:    { type: vision.merge, in: { in0: tip.features, in1: marker.features } }
  undistort:   { type: geometry.undistort, in: { features: features.features }, params: { rig: world } }
  triangulate: { type: geometry.triangulate_midpoint, in: { features: undistort.features }, params: { rig: world } }
  errors:      { type: eval.tracking_error, in: { truth: cameras.truth, features: features.features, points: triangulate.points } }
run: { frames: 360, max_in_flight: 1, clock: simulated, rate_hz: 60 }
