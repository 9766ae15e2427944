# The model-based chain of the paper as a dataflow: detect the target, undistort, triangulate
# through the believed rig, IK through the believed finger, move (open loop: vision does not
# see where the finger went). Runs a fixed number of frames: the target is commanded on every frame.
name: sim_reach_ik
resources:
  world: { type: sim.world, params: { seed: 1, calibration_error: moderate, object_xy_m: [0.075, -0.03], object_size_m: 0.03,
                                       marker_standoff_m: 0.006 } }
stages:
  cameras:     { type: sim.stereo_camera, params: { world: world, noise_sigma: 2.0, antialias: 4 } }
  encoders:    { type: sim.encoders, in: { images: cameras.images }, params: { world: world } }
  object:      { type: vision.threshold, in: { images: cameras.images },
                 params: { feature: object_marker, intensity_min: 215, intensity_max: 240, min_area_px: 20 } }
  undistort:   { type: geometry.undistort, in: { features: object.features }, params: { rig: world } }
  triangulate: { type: geometry.triangulate_midpoint, in: { features: undistort.features }, params: { rig: world } }
  ik:          { type: control.ik, in: { points: triangulate.points, joints: encoders.joints }, params: { finger: world, point: object_marker } }
  hand:        { type: sim.hand, in: { command: ik.command }, params: { world: world } }
run: { frames: 60, max_in_flight: 1, clock: simulated, rate_hz: 60 }
