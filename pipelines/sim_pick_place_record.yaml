# sim_pick_place, recorded for replay: the same world, perception, task and controller as
# sim_pick_place.yaml, and a recording of every frame (both views, stamps, truth, joints) in
# recording/sim_pick_place/. `rhecs run pipelines/replay_pick_place.yaml` runs the perception,
# the task and the controller again on it: the same features and commands, bit for bit.
# build/bin/bench_loop times that replay in the engine against a plain loop of the same stages.
name: sim_pick_place_record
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
  record:   { type: io.stereo_recorder, in: { images: cameras.images, truth: cameras.truth, joints: encoders.joints },
              params: { directory: recording/sim_pick_place } }
  log:      { type: io.recorder, in: { joints: encoders.joints, target: task.target, status: control.status, command: control.command,
                                      features: features.features },
              params: { csv: recording/sim_pick_place/live.csv } }
run: { frames: 0, max_in_flight: 1, clock: simulated, rate_hz: 60 }
