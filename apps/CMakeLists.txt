add_subdirectory(rhecs)
