# The browser tests' batch (report.test.mjs): the signal pipeline at three noise levels, given out
# of order, and two filter cut-offs (8 and 12 Hz: as text 12 would come first), one seed each; small enough to run in a second.
base: ../../pipelines/signal_filter.yaml
vary:
  - name: sigma
    path: stages.noisy.params.sigma
    values: [0.4, 0.05, 0.2]
  - name: cutoff_hz
    path: stages.smooth.params.cutoff_hz
    values: [8, 12]
metrics: [check.rms_error, check.max_abs_error]
output: ../../recording/batch/report_batch
