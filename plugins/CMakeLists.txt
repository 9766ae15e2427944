# One folder per plugin family; one .cpp per stage.
add_subdirectory(signal)
