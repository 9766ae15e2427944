# sim_pick_place.yaml with the rig and the finger read from files instead of the world's belief
# (the visual servo's Jacobian and offsets), as sim_reach_calibrated.yaml is for the reach: by
# default what `rhecs calibrate system` writes (README: "System calibration"); other files with
#   --set resources.rig.params.file=RIG.yaml --set resources.finger.params.file=FINGER.yaml
# No recorder: runs may go side by side.
name: sim_pick_place_calibrated
resources:
  world: { type: sim.world, params: { seed: 1, calibration_error: moderate, object_xy_m: [0.075, -0.03], object_size_m: 0.03,
                                       marker_standoff_m: 0.006,
                                       pad_xy_m: [0.075, 0.035] } }
  rig:    { type: geometry.calibration_file, params: { file: recording/calibrate_system/rig.yaml } }
  finger: { type: geometry.finger_file, params: { file: recording/calibrate_system/finger.yaml } }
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
              params: { rig: rig, finger: finger } }
  hand:     { type: sim.hand, in: { command: control.command }, params: { world: world } }
  errors:   { type: eval.task_error, in: { truth: cameras.truth, target: task.target, status: control.status } }
run: { frames: 0, max_in_flight: 1, clock: simulated, rate_hz: 60 }
