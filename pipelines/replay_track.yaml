# A recording through sim_track's perception, with evaluation: io.playback replays
# recording/sim_track/ (made by pipelines/sim_track_record.yaml) frame by frame, with its stamps
# and its truth; the same detectors, undistortion and triangulation as sim_track.yaml run on it,
# and eval.tracking_error compares them with the recorded truth. The believed rig is the world
# the recording was made in (sim.world, seed 1, no calibration error): only its models are used,
# nothing is rendered. Ends with the recording (run.frames: 0); on the simulated clock every
# recorded frame is replayed, and the features are bit-identical to the live run's.
name: replay_track
resources:
  world: { type: sim.world, params: { seed: 1, calibration_error: none } }
stages:
  play:        { type: io.playback, params: { directory: recording/sim_track } }
  tip:         { type: vision.threshold, in: { images: play.images },
                 params: { feature: fingertip, intensity_min: 241, intensity_max: 255, threshold_fraction: 0.8, min_area_px: 20, centre: rim_fit } }
  marker:      { type: vision.threshold, in: { images: play.images },
                 params: { feature: object_marker, intensity_min: 215, intensity_max: 240, min_area_px: 20, centre: moments } }
  features:    { type: vision.merge, in: { in0: tip.features, in1: marker.features } }
  undistort:   { type: geometry.undistort, in: { features: features.features }, params: { rig: world } }
  triangulate: { type: geometry.triangulate_midpoint, in: { features: undistort.features }, params: { rig: world } }
  errors:      { type: eval.tracking_error, in: { truth: play.truth, features: features.features, points: triangulate.points } }
  log:         { type: io.feature_log, in: { features: features.features, points: triangulate.points },
                 params: { csv: recording/replay_track/features.csv } }
run: { frames: 0, max_in_flight: 1, clock: simulated, rate_hz: 60 }
