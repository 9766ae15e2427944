# One folder per plugin family; one .cpp per stage.
add_subdirectory(signal)
add_subdirectory(sim)
add_subdirectory(io)
add_subdirectory(camera)
add_subdirectory(geometry)
add_subdirectory(vision)
add_subdirectory(eval)
add_subdirectory(control)
