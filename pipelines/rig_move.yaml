# The rig's servos alone, without cameras or a task: the finger follows sim.joint_script's
# waypoints (a frame clock of its own: a world that is only rendered, tiny) through
# dynamixel.hand, and dynamixel.encoders reads it back. A first check of a real chain (--set resources.bus.params.port=/dev/ttyUSB0
# and the finger file) or of the twin's; test_twin runs it with a slow clock for the watchdog.
name: rig_move
resources:
  clock:  { type: sim.world }
  finger: { type: geometry.finger_file, params: { file: recording/twin/finger.yaml } }
  bus:    { type: dynamixel.bus, params: { port: /tmp/rhecs-twin-servos, baud: 1000000, timeout_ms: 50 } }
  servos: { type: dynamixel.finger, params: { bus: bus, finger: finger, grip_id: 4 } }
stages:
  ticks:    { type: sim.stereo_camera, params: { world: clock, antialias: 1, render_finger: false, noise_sigma: 0 } }
  script:   { type: sim.joint_script, in: { images: ticks.images }, params: { loop: false, segment_s: 0.5 } }
  hand:     { type: dynamixel.hand, in: { command: script.command }, params: { servos: servos } }
  encoders: { type: dynamixel.encoders, in: { clock: ticks.images }, params: { servos: servos } }
run: { frames: 150, max_in_flight: 1, clock: realtime, rate_hz: 60 }
