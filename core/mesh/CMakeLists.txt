# Triangle meshes and what is computed on them alone.
add_library(deform_mesh STATIC
  cotangent.cpp
  decimate.cpp
  delaunay.cpp
  locator.cpp
  mesh.cpp
  mesh_io.cpp
  pins.cpp
  reorder.cpp
  shapes.cpp
)
deform_core_library(deform_mesh)
target_link_libraries(deform_mesh PUBLIC deform_base Eigen3::Eigen)
deform_precompile_headers(deform_mesh ${DEFORM_PCH_EIGEN})
