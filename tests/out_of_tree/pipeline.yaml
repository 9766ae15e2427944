# A stage from the installed plugins feeding one built out of tree, checked by another.
stages:
  sine:    { type: signal.sine, params: { amplitude: 0 , offset: 1.5 } }
  shifted: { type: my.offset, in: { in: sine.value }, params: { offset: 2.5 } }
  check:   { type: signal.compare, in: { measured: shifted.out, reference: sine.value } }
run: { frames: 10 }
