# Teaching the place point (paper §3; domain/README.md §5.6): the box is put where the task is to
# put it — here on the pad, centred, its marker at sim_pick_place's place_offset_m from the pad —
# and the cameras watch it; control.teach_place writes its marker's mean distorted pixels in both
# views over 60 frames to recording/taught_place.yaml, which sim_pick_place_taught.yaml reads
# (place_file). Only what the cameras measured goes into the file: no ground truth. With real
# devices a person puts the box there by hand and runs the same stages on the real cameras.
#   build/bin/rhecs run pipelines/sim_teach_place.yaml
name: sim_teach_place
resources:
  world: { type: sim.world, params: { seed: 1, object_xy_m: [0.075, 0.035], object_size_m: 0.03,
                                       marker_standoff_m: 0.006,
                                       pad_xy_m: [0.075, 0.035] } }
stages:
  cameras:  { type: sim.stereo_camera, params: { world: world, noise_sigma: 2.0, antialias: 4 } }
  object:   { type: vision.threshold, in: { images: cameras.images },
              params: { feature: object_marker, intensity_min: 215, intensity_max: 240, min_area_px: 20, centre: moments } }
  teach:    { type: control.teach_place, in: { features: object.features, images: cameras.images },
              params: { feature: object_marker, frames: 60, file: recording/taught_place.yaml } }
run: { frames: 0, max_in_flight: 1, clock: simulated, rate_hz: 60 }
