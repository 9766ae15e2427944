# The segmenters (threshold / colour / corner tracker for the box feature) and the triangulation
# methods (midpoint / DLT / optimal) on the same scripted motion: 3-D error and per-frame cost.
#   build/bin/rhecs batch pipelines/batch/perception.yaml
base: ../sim_track.yaml
vary:
  - name: segmenter
    alternatives:
      threshold: { run.frames: 180 }
      colour:
        run.frames: 180
        stages.cameras.params.mode: bgr
        stages.tip.type: vision.colour_segment
        stages.tip.params.intensity_min: ""
        stages.tip.params.intensity_max: ""
        stages.tip.params.threshold_fraction: ""
        stages.tip.params.hue_min: 170
        stages.tip.params.hue_max: 10
        stages.tip.params.saturation_min: 120
        stages.marker.type: vision.colour_segment
        stages.marker.params.intensity_min: ""
        stages.marker.params.intensity_max: ""
        stages.marker.params.hue_min: 50
        stages.marker.params.hue_max: 70
        stages.marker.params.saturation_min: 120
      corner:
        run.frames: 180
        stages.marker.type: vision.corner_tracker
        stages.marker.params.feature: object_corner
        stages.marker.params.intensity_min: ""
        stages.marker.params.intensity_max: ""
        stages.marker.params.min_area_px: ""
        stages.marker.params.centre: ""
        stages.marker.params.initial_px: [278, 255, 275, 253]
  - name: triangulation
    alternatives:
      midpoint: { stages.triangulate.type: geometry.triangulate_midpoint }
      dlt: { stages.triangulate.type: geometry.triangulate_dlt }
      optimal: { stages.triangulate.type: geometry.triangulate_optimal }
repeat: { path: resources.world.params.seed, count: 2 }
metrics: [errors.fingertip.rms_mm, errors.object_marker.rms_mm, errors.object_corner.rms_mm, stats.tip.mean_us,
          stats.marker.mean_us, stats.triangulate.mean_us]
output: ../../recording/batch/perception
