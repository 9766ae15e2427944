# The model-based chain of the paper as a dataflow: detect, undistort, triangulate through the
# believed rig, IK through the believed finger, move (open loop: vision does not see where the
# finger went). sim_reach.yaml is the same task by the visual servo. The world is the
# pick-and-place one; move the box with resources.world.params.object_xy_m. The rig and finger
# are the world's belief; sim_reach_calibrated.yaml is this pipeline with them read from files
# (resources rig: geometry.calibration_file, finger: geometry.finger_file; the undistort and
# triangulate stages' rig and the control stage's finger point at them), e.g. those
# `rhecs calibrate system` writes.
name: sim_reach_model_based
resources:
  world: { type: sim.world, params: { seed: 1, calibration_error: moderate, object_xy_m: [0.075, -0.03], object_size_m: 0.03,
                                       marker_standoff_m: 0.006 } }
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
  undistort:   { type: geometry.undistort, in: { features: features.features }, params: { rig: world } }
  triangulate: { type: geometry.triangulate_midpoint, in: { features: undistort.features }, params: { rig: world } }
  control:  { type: control.model_based, in: { target: reach.target, points: triangulate.points, joints: encoders.joints },
              params: { finger: world } }
  hand:     { type: sim.hand, in: { command: control.command }, params: { world: world } }
  errors:   { type: eval.task_error, in: { truth: cameras.truth, target: reach.target, status: control.status } }
run: { frames: 0, max_in_flight: 1, clock: simulated, rate_hz: 60 }
