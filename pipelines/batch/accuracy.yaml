# The paper's experiment, answered (§9: 4 mm at the centre of the workspace, 6 mm at its edges):
# the fingertip to the box's grasp tab with the box at 9 places over the finger's reachable
# workspace (the middle one near its centre; "far" places have the finger almost stretched),
# at each calibration error level (and `large` after the system calibration, and after the paper's
# whole procedure), by each controller,
# 5 seeds each (450 runs); the cameras calibrated first for `stereo_then_system`:
#   build/bin/rhecs run pipelines/sim_calibration_views.yaml
#   build/bin/rhecs calibrate stereo --left recording/sim_calibration/left/*.png \
#     --right recording/sim_calibration/right/*.png --size 9x6 --square 0.028 --output recording/sim_rig.yaml
#   build/bin/rhecs batch pipelines/batch/accuracy.yaml
base: ../sim_reach.yaml
vary:
  - name: target
    alternatives:
      centre:     { resources.world.params.object_xy_m: [0.075, 0.0] }
      near:       { resources.world.params.object_xy_m: [0.060, 0.0] }
      far:        { resources.world.params.object_xy_m: [0.085, 0.0] }
      left:       { resources.world.params.object_xy_m: [0.075, -0.04] }
      right:      { resources.world.params.object_xy_m: [0.075, 0.04] }
      near_left:  { resources.world.params.object_xy_m: [0.060, -0.04] }
      near_right: { resources.world.params.object_xy_m: [0.060, 0.04] }
      far_left:   { resources.world.params.object_xy_m: [0.085, -0.04] }
      far_right:  { resources.world.params.object_xy_m: [0.085, 0.04] }
  - name: calibration
    alternatives:
      none:       { resources.world.params.calibration_error: none }
      moderate:   { resources.world.params.calibration_error: moderate }
      large:      { resources.world.params.calibration_error: large }
      # large, then the system calibration from the finger's own motions (domain/README.md §8.2),
      # simulated: the base pose, joint offsets, links and both cameras' focal lengths and centres
      calibrated: { resources.world.params.calibration_error: large, resources.world.params.system_calibration: true }
      # the paper's whole procedure: the cameras by a stereo calibration of rendered views first
      # (recording/sim_rig.yaml, its world the left camera's), then the finger's base, offsets
      # and links by the system calibration, from a finger belief with large errors
      stereo_then_system: { resources.world.params.calibration_error: large, resources.world.params.belief_rig_file: recording/sim_rig.yaml,
                            resources.world.params.system_calibration: true, resources.world.params.system_calibration_intrinsics: false }
  - name: controller
    alternatives:
      visual_servo: { base: ../sim_reach.yaml }
      model_based:  { base: ../sim_reach_model_based.yaml }
repeat: { path: resources.world.params.seed, count: 5 }
metrics: [errors.reach_error_mm, reach.success, reach.frames_to_arrive]
# the paper's accuracy (§9), drawn across the error's box plots
references: { errors.reach_error_mm: [{ value: 4, label: "paper, centre" }, { value: 6, label: "paper, edges" }] }
output: ../../recording/batch/accuracy
