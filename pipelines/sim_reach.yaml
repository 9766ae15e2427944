# Reach one target: the fingertip to the box's grasp tab, by the closed loop (the visual servo).
# sim_reach_model_based.yaml is the same task by the model-based chain. The world is the
# pick-and-place one; move the box with resources.world.params.object_xy_m.
name: sim_reach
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
  control:  { type: control.visual_servo, in: { target: reach.target, features: features.features, joints: encoders.joints },
              params: { rig: world, finger: world } }
  hand:     { type: sim.hand, in: { command: control.command }, params: { world: world } }
  errors:   { type: eval.task_error, in: { truth: cameras.truth, target: reach.target, status: control.status } }
run: { frames: 0, max_in_flight: 1, clock: simulated, rate_hz: 60 }
