# The engine alone on the realtime clock: a source, 8 trivial stages and a sink at 60 Hz
# (test stages: run with --plugin-path build/tests/plugins). Its source-out → command-out is the
# engine's own cost on a frame after the threads slept to the next tick.
stages:
  s0: { type: test.source }
  s1: { type: test.pass, in: { in: s0.value } }
  s2: { type: test.pass, in: { in: s1.out } }
  s3: { type: test.pass, in: { in: s2.out } }
  s4: { type: test.pass, in: { in: s3.out } }
  s5: { type: test.pass, in: { in: s4.out } }
  s6: { type: test.pass, in: { in: s5.out } }
  s7: { type: test.pass, in: { in: s6.out } }
  s8: { type: test.pass, in: { in: s7.out } }
  sink: { type: test.sink, in: { in: s8.out } }
run: { frames: 300, clock: realtime, rate_hz: 60, max_in_flight: 1 }
