# The pick-and-place's perception, task and controller on a recording (made by
# pipelines/sim_pick_place_record.yaml): io.playback replays recording/sim_pick_place/ with its
# joint readings, every view decoded at the start (preload), so that a frame costs what follows
# the camera only. Open loop: nothing acts, but the features are those of the live run, so the
# task and the controller make the same targets and commands, bit for bit (their log against
# the live run's). The believed rig and finger are the live run's (sim.world, seed 1, moderate
# calibration error): only its models are used, nothing is rendered.
# build/bin/bench_loop times it against a plain loop of the same stages.
name: replay_pick_place
resources:
  world: { type: sim.world, params: { seed: 1, calibration_error: moderate, object_xy_m: [0.075, -0.03], object_size_m: 0.03,
                                       marker_standoff_m: 0.006,
                                       pad_xy_m: [0.075, 0.035] } }
stages:
  play:     { type: io.playback, params: { directory: recording/sim_pick_place, preload: true } }
  tip:      { type: vision.threshold, in: { images: play.images },
              params: { feature: fingertip, intensity_min: 241, intensity_max: 255, level: window, min_area_px: 20, centre: rim_fit } }
  object:   { type: vision.threshold, in: { images: play.images },
              params: { feature: object_marker, intensity_min: 215, intensity_max: 240, min_area_px: 20, centre: moments } }
  pad:      { type: vision.threshold, in: { images: play.images },
              params: { feature: pad, intensity_min: 105, intensity_max: 135, threshold_fraction: 0.7, min_area_px: 200, max_area_px: 20000, centre: moments } }
  features: { type: vision.merge, in: { in0: tip.features, in1: object.features, in2: pad.features }, params: { inputs: 3 } }
  task:     { type: control.pick_place, in: { features: features.features, joints: play.joints, status: control.status@prev },
              params: { grasp_offset_m: [0, 0, 0], place_offset_m: [0.021, 0, 0.015] } }
  control:  { type: control.visual_servo, in: { target: task.target, features: features.features, joints: play.joints },
              params: { rig: world, finger: world } }
  log:      { type: io.recorder, in: { joints: play.joints, target: task.target, status: control.status, command: control.command,
                                      features: features.features },
              params: { csv: recording/sim_pick_place/replay.csv } }
run: { frames: 0, max_in_flight: 1, clock: simulated, rate_hz: 60 }
