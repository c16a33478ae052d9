add_subdirectory(core)
add_subdirectory(server)
add_subdirectory(schema)
add_subdirectory(web)
