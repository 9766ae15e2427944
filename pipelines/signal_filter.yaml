# The smallest real pipeline: a 1 Hz sine, measured with noise, recovered by a low-pass filter,
# compared with the clean signal. Until the pick-and-place pipeline exists, this is the default.
name: signal_filter
stages:
  sine:   { type: signal.sine, params: { amplitude: 1.0, frequency_hz: 1.0 } }
  noisy:  { type: signal.noise, in: { in: sine.value }, params: { sigma: 0.2, seed: 7 } }
  smooth: { type: signal.lowpass, in: { in: noisy.out }, params: { cutoff_hz: 4.0 } }
  check:  { type: signal.compare, in: { measured: smooth.out, reference: sine.value }, params: { skip_frames: 60 } }
run: { frames: 600, max_in_flight: 4, clock: simulated, rate_hz: 60 }
