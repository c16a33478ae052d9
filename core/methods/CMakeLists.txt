# The deformation methods driven by pins and targets.
add_library(deform_methods STATIC
  arap.cpp
  arap_interpolation.cpp
  baselines.cpp
  mls.cpp
  pin_roles.cpp
  two_step_arap.cpp
)
deform_core_library(deform_methods)
target_link_libraries(deform_methods
  PUBLIC deform_mesh
  PRIVATE deform_numeric OpenMP::OpenMP_CXX)
deform_precompile_headers(deform_methods ${DEFORM_PCH_EIGEN})
