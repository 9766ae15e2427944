# The pick-and-place on a real rig: only real-device stages. Two cameras (here one side-by-side
# stream; a lab with two USB cameras sets left: /dev/video0, right: /dev/video2 and no split),
# the finger's three joints and grip as Dynamixel X servos on a serial port, and the rig and
# finger files of its calibration (`rhecs calibrate stereo`, then `rhecs calibrate system`).
# As written it runs against twin_rig.yaml (the simulated room behind the same protocols); on a
# real rig: --set resources.bus.params.port=/dev/ttyUSB0 and the calibration files' paths. The
# detectors, the task and the controller are sim_pick_place.yaml's.
name: rig_pick_place
resources:
  rig:    { type: geometry.calibration_file, params: { file: recording/twin/rig.yaml } }
  finger: { type: geometry.finger_file, params: { file: recording/twin/finger.yaml } }
  bus:    { type: dynamixel.bus, params: { port: /tmp/rhecs-twin-servos, baud: 1000000, timeout_ms: 50 } }
  servos: { type: dynamixel.finger, params: { bus: bus, finger: finger, grip_id: 4 } }
stages:
  cameras:  { type: camera.stereo, params: { left: "tcp://127.0.0.1:5600", split: side_by_side, width_px: 1280, height_px: 480 } }
  encoders: { type: dynamixel.encoders, in: { clock: cameras.images }, params: { servos: servos } }
  tip:      { type: vision.threshold, in: { images: cameras.images },
              params: { feature: fingertip, intensity_min: 241, intensity_max: 255, level: window, min_area_px: 20, centre: rim_fit } }
  object:   { type: vision.threshold, in: { images: cameras.images },
              params: { feature: object_marker, intensity_min: 215, intensity_max: 240, min_area_px: 20, centre: moments } }
  pad:      { type: vision.threshold, in: { images: cameras.images },
              params: { feature: pad, intensity_min: 105, intensity_max: 135, threshold_fraction: 0.7, min_area_px: 200, max_area_px: 20000, centre: moments } }
  features: { type: vision.merge, in: { in0: tip.features, in1: object.features, in2: pad.features }, params: { inputs: 3 } }
  task:     { type: control.pick_place, in: { features: features.features, joints: encoders.joints, status: control.status@prev },
              params: { grasp_offset_m: [0, 0, 0], place_offset_m: [0.021, 0, 0.015] } }
  control:  { type: control.visual_servo, in: { target: task.target, features: features.features, joints: encoders.joints },
              params: { rig: rig, finger: finger } }
  hand:     { type: dynamixel.hand, in: { command: control.command }, params: { servos: servos } }
run: { frames: 0, max_in_flight: 1, clock: source, rate_hz: 60 }
