# Look at what the simulated cameras see: the finger sweeps through a scripted joint trajectory
# over the box and the pad; every 6th frame's views are written as PNG files in
# recording/sim_view/left/ and right/ (listed, with their stamps, in frames.csv), with the ground
# truth of every feature, every frame, in recording/sim_view/truth.csv. io.playback replays it.
name: sim_view
resources:
  world: { type: sim.world, params: { seed: 1 } }
stages:
  cameras: { type: sim.stereo_camera, params: { world: world, noise_sigma: 2.0 } }
  script:  { type: sim.joint_script, in: { images: cameras.images }, params: { segment_s: 1.0 } }
  hand:    { type: sim.hand, in: { command: script.command }, params: { world: world } }
  record:  { type: io.stereo_recorder, in: { images: cameras.images, truth: cameras.truth },
             params: { directory: recording/sim_view, every_n: 6 } }
run: { frames: 240, max_in_flight: 1, clock: simulated, rate_hz: 60 }
