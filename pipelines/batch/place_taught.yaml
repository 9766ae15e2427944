# The place point taught (paper §3; domain/README.md §5.6) against the offset from the pad mapped
# through the believed rig (the reference, sim_pick_place.yaml's way), at the three calibration
# levels, at `large` after the system calibration, and after the paper's whole procedure, 30
# seeds each (300 runs): the box's true distance from the place point at the end
# (object_on_pad_error_mm) and whether the task was done. Teach once, calibrate the cameras
# once, then run the batch:
#   build/bin/rhecs run pipelines/sim_teach_place.yaml      # → recording/taught_place.yaml
#   build/bin/rhecs run pipelines/sim_calibration_views.yaml
#   build/bin/rhecs calibrate stereo --left recording/sim_calibration/left/*.png \
#     --right recording/sim_calibration/right/*.png --size 9x6 --square 0.028 --output recording/sim_rig.yaml
#   nice build/bin/rhecs batch pipelines/batch/place_taught.yaml --jobs 2
# The base has no recorder, so runs may go side by side.
base: ../sim_pick_place_taught.yaml
vary:
  - name: place
    alternatives:
      taught: { stages.task.params.place_file: recording/taught_place.yaml }
      offset: { stages.task.params.place_file: "" }
  - name: calibration
    alternatives:
      none:       { resources.world.params.calibration_error: none }
      moderate:   { resources.world.params.calibration_error: moderate }
      large:      { resources.world.params.calibration_error: large }
      # large, then the system calibration from the finger's motions, simulated (domain/README.md §8.2)
      calibrated: { resources.world.params.calibration_error: large, resources.world.params.system_calibration: true }
      # the paper's whole procedure: the cameras by a stereo calibration of rendered views first
      # (recording/sim_rig.yaml, its world the left camera's), then the finger's base, offsets
      # and links by the system calibration, from a finger belief with large errors
      stereo_then_system: { resources.world.params.calibration_error: large, resources.world.params.belief_rig_file: recording/sim_rig.yaml,
                            resources.world.params.system_calibration: true, resources.world.params.system_calibration_intrinsics: false }
repeat: { path: resources.world.params.seed, count: 30 }
metrics: [errors.object_on_pad_error_mm, errors.place_error_mm, errors.reach_error_mm, task.success, task.frames]
output: ../../recording/batch/place_taught
