# signal: scalar signal stages (a source, a noise model, a filter, a comparison sink). The
# smallest real pipeline the engine runs, and a model for writing stages.
rhecs_add_plugin(rhecs_signal SOURCES
  sine.cpp
  noise.cpp
  lowpass.cpp
  compare.cpp
)
