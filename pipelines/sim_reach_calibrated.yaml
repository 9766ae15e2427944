# sim_reach_model_based.yaml with the rig and the finger read from files instead of the world's
# belief: by default what `rhecs calibrate system recording/calibrate_system ...` writes after
# sim_calibrate_system.yaml (README: "System calibration"); other files with
#   --set resources.rig.params.file=RIG.yaml --set resources.finger.params.file=FINGER.yaml
# The world's own belief is then unused: only its truth (the cameras, the finger) and its noise
# matter, so give it the seed of the calibration run to compare with sim_reach_model_based.yaml.
name: sim_reach_calibrated
resources:
  world:  { type: sim.world, params: { seed: 1, calibration_error: large, object_xy_m: [0.075, 0.0], object_size_m: 0.03,
                                        marker_standoff_m: 0.006 } }
  rig:    { type: geometry.calibration_file, params: { file: recording/calibrate_system/rig.yaml } }
  finger: { type: geometry.finger_file, params: { file: recording/calibrate_system/finger.yaml } }
stages:
  cameras:  { type: sim.stereo_camera, params: { world: world, noise_sigma: 2.0, antialias: 4 } }
  encoders: { type: sim.encoders, in: { images: cameras.images }, params: { world: world } }
  tip:      { type: vision.threshold, in: { images: cameras.images },
              params: { feature: fingertip, intensity_min: 241, intensity_max: 255, threshold_fraction: 0.8, min_area_px: 20, centre: rim_fit } }
  object:   { type: vision.threshold, in: { images: cameras.images },
              params: { feature: object_marker, intensity_min: 215, intensity_max: 240, threshold_fraction: 0.9, min_area_px: 20, centre: moments } }
  features: { type: vision.merge, in: { in0: tip.features, in1: object.features } }
  reach:    { type: control.reach, in: { features: features.features, status: control.status@prev },
              params: { target_feature: object_marker } }
  undistort:   { type: geometry.undistort, in: { features: features.features }, params: { rig: rig } }
  triangulate: { type: geometry.triangulate_midpoint, in: { features: undistort.features }, params: { rig: rig } }
  control:  { type: control.model_based, in: { target: reach.target, points: triangulate.points, joints: encoders.joints },
              params: { finger: finger } }
  hand:     { type: sim.hand, in: { command: control.command }, params: { world: world } }
  errors:   { type: eval.task_error, in: { truth: cameras.truth, target: reach.target, status: control.status } }
run: { frames: 0, max_in_flight: 1, clock: simulated, rate_hz: 60 }
