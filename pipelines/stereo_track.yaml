# Two cameras through a calibration file: each view's markers found by thresholding, undistorted
# and triangulated through the calibrated rig, every feature and point logged to
# recording/stereo_track/features.csv. By default the cameras are the two image sequences that
# `build/bin/rhecs run pipelines/sim_view.yaml` records (recording/sim_view/left, right: frames
# numbered at 60 Hz), calibrated by the rig that recorded them (pipelines/calibration/default_rig.yaml).
# A real rig: two V4L2 cameras and its calibration file (README: "Real cameras"):
#   build/bin/rhecs run pipelines/stereo_track.yaml --set stages.cameras.params.left=/dev/video0 \
#     --set stages.cameras.params.right=/dev/video2 --set resources.rig.params.file=my_rig.yaml --set run.clock=source
name: stereo_track
resources:
  rig: { type: geometry.calibration_file, params: { file: pipelines/calibration/default_rig.yaml } }
stages:
  cameras:     { type: camera.stereo, params: { left: "recording/sim_view/left/%06d.png", right: "recording/sim_view/right/%06d.png",
                                                sequence_fps: 60, pair_tolerance_s: 0.001 } }
  tip:         { type: vision.threshold, in: { images: cameras.images },
                 params: { feature: fingertip, intensity_min: 241, intensity_max: 255, threshold_fraction: 0.8, min_area_px: 20, centre: rim_fit } }
  marker:      { type: vision.threshold, in: { images: cameras.images },
                 params: { feature: object_marker, intensity_min: 215, intensity_max: 240, min_area_px: 20, centre: moments } }
  features:    { type: vision.merge, in: { in0: tip.features, in1: marker.features } }
  undistort:   { type: geometry.undistort, in: { features: features.features }, params: { rig: rig } }
  triangulate: { type: geometry.triangulate_midpoint, in: { features: undistort.features }, params: { rig: rig } }
  log:         { type: io.feature_log, in: { features: features.features, points: triangulate.points },
                 params: { csv: recording/stereo_track/features.csv } }
run: { frames: 0, max_in_flight: 1, clock: simulated }
