# Two 100 µs branches from the source, joined, at 60 Hz (test stages: --plugin-path
# build/tests/plugins): source-out → command-out less the 100 µs is what starting the second
# branch on another thread costs after the threads slept.
stages:
  s0: { type: test.source }
  a: { type: test.spin, in: { in: s0.value }, params: { spin_us: 100 } }
  b: { type: test.spin, in: { in: s0.value }, params: { spin_us: 100 } }
  sum: { type: test.add, in: { a: a.out, b: b.out } }
  sink: { type: test.sink, in: { in: sum.sum } }
run: { frames: 300, clock: realtime, rate_hz: 60, max_in_flight: 1 }
