# A seed with what pipelines/batch/ does not have: a range sweep, an alternative with its own base
# and overrides, a list of seeds, stage statistics.
base: ../sim_reach.yaml
vary:
  - name: k_p
    path: stages.control.params.k_p_per_s
    range: [4, 16, 4]
  - name: length
    alternatives:
      whole: { base: ../sim_reach.yaml }
      short: { base: ../sim_reach.yaml, run.frames: 120 }
repeat: { path: resources.world.params.seed, seeds: [1, 2, 3] }
metrics: [errors.reach_error_mm, stats.frames_per_s, stats.reach.p99_us]
output: results/sweep
