# The browser tests' pipeline (live_view.test.mjs): the paper's pick and place of
# pipelines/sim_pick_place.yaml, at 30 frames/s in real time so that a page can watch it, with every
# frame's detected features written to a CSV (io.feature_log): what the page's overlay is checked
# against. The test sets the CSV's path (--set stages.log.params.csv=...).
name: view_pick_place
resources:
  world: { type: sim.world, params: { seed: 1, calibration_error: moderate, object_xy_m: [0.075, -0.03], object_size_m: 0.03,
                                       marker_standoff_m: 0.006,
                                       pad_xy_m: [0.075, 0.035] } }
stages:
  cameras:  { type: sim.stereo_camera, params: { world: world, noise_sigma: 2.0, antialias: 4 } }
  encoders: { type: sim.encoders, in: { images: cameras.images }, params: { world: world } }
  tip:      { type: vision.threshold, in: { images: cameras.images },
              params: { feature: fingertip, intensity_min: 241, intensity_max: 255, level: window, min_area_px: 20, centre: rim_fit } }
  object:   { type: vision.threshold, in: { images: cameras.images },
              params: { feature: object_marker, intensity_min: 215, intensity_max: 240, min_area_px: 20, centre: moments } }
  pad:      { type: vision.threshold, in: { images: cameras.images },
              params: { feature: pad, intensity_min: 105, intensity_max: 135, threshold_fraction: 0.7, min_area_px: 200, max_area_px: 20000, centre: moments } }
  features: { type: vision.merge, in: { in0: tip.features, in1: object.features, in2: pad.features }, params: { inputs: 3 } }
  task:     { type: control.pick_place, in: { features: features.features, joints: encoders.joints, status: control.status@prev },
              params: { grasp_offset_m: [0, 0, 0], place_offset_m: [0.021, 0, 0.015] } }
  control:  { type: control.visual_servo, in: { target: task.target, features: features.features, joints: encoders.joints },
              params: { rig: world, finger: world } }
  hand:     { type: sim.hand, in: { command: control.command }, params: { world: world } }
  errors:   { type: eval.task_error, in: { truth: cameras.truth, target: task.target, status: control.status } }
  placed:   { type: eval.object_error, in: { truth: cameras.truth, true_joints: hand.true_joints },
              params: { place_offset_m: [0.021, 0, 0.015] } }
  log:      { type: io.feature_log, in: { features: features.features }, params: { csv: recording/view_pick_place_features.csv } }
run: { frames: 0, max_in_flight: 1, clock: realtime, rate_hz: 30 }
