# The pick-and-place split across two PCs (issue 18), the camera side: the two cameras and the
# detectors, whose features go to the control PC (split_control_pc.yaml) over ZeroMQ. As written
# both run on this machine against the digital twin (twin_rig.yaml: the simulated room behind the
# real camera stream and servo protocols), over TCP on 127.0.0.1:
#   rhecs run pipelines/twin_rig.yaml &
#   rhecs run pipelines/split_camera_pc.yaml &
#   rhecs run pipelines/split_control_pc.yaml; kill -INT %2
# Across two machines: a key pair each (rhecs keys create keys/camera_pc, keys/control_pc), the
# control PC's keys/control_pc.key copied into this PC's keys/allowed/, this PC's keys/camera_pc.key
# to the control PC, and here:
#   --set stages.send.params.address=tcp://0.0.0.0:5610
#   --set stages.send.params.curve_secret_key=keys/camera_pc.key_secret
#   --set stages.send.params.curve_clients=keys/allowed
# The camera side is a server: it runs until stopped (Ctrl-C), or fails when its cameras stop.
name: split_camera_pc
stages:
  cameras:  { type: camera.stereo, params: { left: "tcp://127.0.0.1:5600", split: side_by_side, width_px: 1280, height_px: 480 } }
  tip:      { type: vision.threshold, in: { images: cameras.images },
              params: { feature: fingertip, intensity_min: 241, intensity_max: 255, level: window, min_area_px: 20, centre: rim_fit } }
  object:   { type: vision.threshold, in: { images: cameras.images },
              params: { feature: object_marker, intensity_min: 215, intensity_max: 240, min_area_px: 20, centre: moments } }
  pad:      { type: vision.threshold, in: { images: cameras.images },
              params: { feature: pad, intensity_min: 105, intensity_max: 135, threshold_fraction: 0.7, min_area_px: 200, max_area_px: 20000, centre: moments } }
  features: { type: vision.merge, in: { in0: tip.features, in1: object.features, in2: pad.features }, params: { inputs: 3 } }
  send:     { type: net.publish, in: { in: features.features }, params: { packet: features.pixels, address: "tcp://127.0.0.1:5610", queue: 2 } }
run: { frames: 0, max_in_flight: 1, clock: source, rate_hz: 60 }
