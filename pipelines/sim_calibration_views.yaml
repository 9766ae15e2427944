# Calibration views of the simulated rig (issue 14): a 9×6 chessboard (28 mm squares, a 12 mm
# light border) held up at the workspace, ~0.95 m from the cameras, in 20 poses tilted 22–37°
# (tilt_rad 0.65, every third view 0.6 of it) and moved out across both images as far as the
# whole board stays in both (sim.calibration_board), seen by both true cameras (f = 8 mm, 7.5 µm
# pixels, Tsai q = 1200 /m²; anti-aliased 6×6, noise σ = 2 grey levels), recorded as PNG pairs in
# recording/sim_calibration/left/ and right/, with the board's true points in truth.csv. Then:
#   rhecs calibrate stereo --left recording/sim_calibration/left/*.png \
#     --right recording/sim_calibration/right/*.png --size 9x6 --square 0.028 --output sim_rig.yaml
# and compare with pipelines/calibration/default_rig.yaml (the true rig; its world is the
# room's, the calibration's the left camera's). A circle grid: --set
# stages.cameras.params.pattern=circles (then --pattern circles, --square the spacing). A second
# run into the same folder is refused.
name: sim_calibration_views
resources:
  world: { type: sim.world, params: { seed: 1, calibration_error: none } }
stages:
  cameras: { type: sim.calibration_board,
             params: { world: world, pattern: chessboard, size: [9, 6], spacing_m: 0.028, border_m: 0.012,
                       views: 20, tilt_rad: 0.65, roll_rad: 0.15, inner_reach: 0.4, noise_sigma: 2.0, antialias: 6 } }
  record:  { type: io.stereo_recorder, in: { images: cameras.images, truth: cameras.truth },
             params: { directory: recording/sim_calibration } }
run: { frames: 20, max_in_flight: 1, clock: simulated, rate_hz: 1 }
