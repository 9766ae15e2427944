# The pick-and-place task with backlash in the finger's joints (sim.world's backlash_rad, every
# joint), without and with encoder noise, 10 seeds each: whether the task succeeds, the true
# grasp and place errors, the frames.
# With backlash the visual servo hunts about each goal and arrives by its hunting test
# (control.visual_servo's arrive_band_px, arrive_band_frames). 60 runs, one at a time: every run
# records to the pipeline's one CSV, which a second run at the same time may not open.
#   build/bin/rhecs batch pipelines/batch/backlash.yaml --jobs 1
base: ../sim_pick_place.yaml
vary:
  - name: backlash
    path: resources.world.params.backlash_rad
    values: [0, 0.01, 0.02]
  - name: encoder_noise
    path: resources.world.params.encoder_noise_rad
    values: [0, 0.005]
repeat: { path: resources.world.params.seed, count: 10 }
metrics: [task.success, errors.reach_error_mm, errors.place_error_mm, errors.object_on_pad_error_mm, task.frames]
output: ../../recording/batch/backlash
