# The pick-and-place split across two PCs (issue 18), the control side: the features from the
# camera PC (split_camera_pc.yaml) over ZeroMQ, the finger's servos on its serial port, the task,
# the visual servo and the hand: rig_pick_place.yaml's, with the cameras and detectors elsewhere.
# Each frame is a packet of features as it arrives; the servos are read when it does. It ends
# with the task (exit 0 when done), or fails when no features come for 3 s. Across two machines,
# with the keys of split_camera_pc.yaml:
#   --set stages.recv.params.address=tcp://CAMERA_PC:5610
#   --set stages.recv.params.curve_secret_key=keys/control_pc.key_secret
#   --set stages.recv.params.curve_server_key=keys/camera_pc.key
name: split_control_pc
resources:
  rig:    { type: geometry.calibration_file, params: { file: recording/twin/rig.yaml } }
  finger: { type: geometry.finger_file, params: { file: recording/twin/finger.yaml } }
  bus:    { type: dynamixel.bus, params: { port: /tmp/rhecs-twin-servos, baud: 1000000, timeout_ms: 50 } }
  servos: { type: dynamixel.finger, params: { bus: bus, finger: finger, grip_id: 4 } }
stages:
  recv:     { type: net.subscribe, params: { packet: features.pixels, address: "tcp://127.0.0.1:5610", timeout_s: 3, on_timeout: fail, queue: 2 } }
  encoders: { type: dynamixel.encoders, in: { clock: recv.out }, params: { servos: servos, clock_type: features.pixels } }
  task:     { type: control.pick_place, in: { features: recv.out, joints: encoders.joints, status: control.status@prev },
              params: { grasp_offset_m: [0, 0, 0], place_offset_m: [0.021, 0, 0.015] } }
  control:  { type: control.visual_servo, in: { target: task.target, features: recv.out, joints: encoders.joints },
              params: { rig: rig, finger: finger } }
  hand:     { type: dynamixel.hand, in: { command: control.command }, params: { servos: servos } }
run: { frames: 0, max_in_flight: 1, clock: source, rate_hz: 60 }
