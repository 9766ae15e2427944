# The system calibration's recording (issue 14; paper §9: "tracking the robot through a series of
# known motions"): the finger goes through rest poses (calibrationPoses's grid over its joints,
# kept in front of both cameras; or a list, stages.poses.params.poses_rad), and at each, once the
# joints have settled, the fingertip's pixels and the joints averaged over some frames make a
# row of recording/calibrate_system/poses.csv. The world is believed with a large calibration
# error; it writes that belief (the rig and finger the run started with) next to the poses. Then
#   build/bin/rhecs calibrate system recording/calibrate_system --rig recording/calibrate_system/belief_rig.yaml \
#       --finger recording/calibrate_system/belief_finger.yaml --links --intrinsics
# writes recording/calibrate_system/rig.yaml and finger.yaml, which sim_reach_calibrated.yaml
# reaches with. With real devices: the cameras, encoders and hand of the rig, the same poses and
# log stages, the rig and finger files believed (geometry.calibration_file, geometry.finger_file).
name: sim_calibrate_system
resources:
  world: { type: sim.world, params: { seed: 1, calibration_error: large, object_xy_m: [-0.2, 0.2],
                                       write_belief_rig: recording/calibrate_system/belief_rig.yaml,
                                       write_belief_finger: recording/calibrate_system/belief_finger.yaml } }
stages:
  cameras:  { type: sim.stereo_camera, params: { world: world, noise_sigma: 2.0, antialias: 4 } }
  encoders: { type: sim.encoders, in: { images: cameras.images }, params: { world: world } }
  tip:      { type: vision.threshold, in: { images: cameras.images },
              params: { feature: fingertip, intensity_min: 241, intensity_max: 255, threshold_fraction: 0.8, min_area_px: 20, centre: rim_fit } }
  poses:    { type: control.calibration_poses, in: { joints: encoders.joints, features: tip.features },
              params: { rig: world, finger: world, per_joint: 3, settle_frames: 10, average_frames: 10 } }
  hand:     { type: sim.hand, in: { command: poses.command }, params: { world: world } }
  log:      { type: io.pose_log, in: { observation: poses.observation }, params: { folder: recording/calibrate_system } }
run: { frames: 0, max_in_flight: 1, clock: simulated, rate_hz: 60 }
