# sim_track, recorded for replay: the same world, script and perception as sim_track.yaml, plus
# the encoders' readings, and a recording of every frame (both views, stamps, truth, joints) in
# recording/sim_track/ and the detected features and triangulated points in
# recording/sim_track/features.csv. `rhecs run pipelines/replay_track.yaml` runs the perception
# again on the recording: the same features, bit for bit, and the same errors.
name: sim_track_record
resources:
  world: { type: sim.world, params: { seed: 1, calibration_error: none } }
stages:
  cameras:     { type: sim.stereo_camera, params: { world: world, noise_sigma: 2.0, antialias: 6 } }
  encoders:    { type: sim.encoders, in: { images: cameras.images }, params: { world: world } }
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
  record:      { type: io.stereo_recorder, in: { images: cameras.images, truth: cameras.truth, joints: encoders.joints },
                 params: { directory: recording/sim_track } }
  log:         { type: io.feature_log, in: { features: features.features, points: triangulate.points },
                 params: { csv: recording/sim_track/features.csv } }
run: { frames: 360, max_in_flight: 1, clock: simulated, rate_hz: 60 }
