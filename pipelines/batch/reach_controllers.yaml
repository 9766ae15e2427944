# Visual servo against model based, at the three calibration levels, 3 seeds each: the reach
# error and frames. A small batch (18 runs, about 10 s on two cores):
#   build/bin/rhecs batch pipelines/batch/reach_controllers.yaml
base: ../sim_reach.yaml
vary:
  - name: controller
    alternatives:
      visual_servo: { base: ../sim_reach.yaml }
      model_based:  { base: ../sim_reach_model_based.yaml }
  - name: calibration
    path: resources.world.params.calibration_error
    values: [none, moderate, large]
repeat: { path: resources.world.params.seed, count: 3 }
metrics: [errors.reach_error_mm, reach.success, reach.frames_to_arrive, stats.frames_per_s]
output: ../../recording/batch/reach_controllers
