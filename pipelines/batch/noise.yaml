# The pick-and-place task at camera noise σ = 2 (the default), 16 and 24 grey levels, 10 seeds
# each: whether the task succeeds, the true grasp and place errors, the frames. The detectors'
# learned windows, smoothing and tracking (README: "Detection on real images") are what keep
# the fingertip at σ = 16. 30 runs, one at a time (every run records to the pipeline's one CSV).
#   build/bin/rhecs batch pipelines/batch/noise.yaml --jobs 1
base: ../sim_pick_place.yaml
vary:
  - name: noise_sigma
    path: stages.cameras.params.noise_sigma
    values: [2, 16, 24]
repeat: { path: resources.world.params.seed, count: 10 }
metrics: [task.success, errors.reach_error_mm, errors.place_error_mm, errors.object_on_pad_error_mm, task.frames]
output: ../../recording/batch/noise
