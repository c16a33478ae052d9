# Bounded biharmonic weights and linear blend skinning over handles.
add_library(deform_skinning STATIC bbw.cpp handles.cpp lbs.cpp)
deform_core_library(deform_skinning)
target_link_libraries(deform_skinning
  PUBLIC deform_mesh
  PRIVATE deform_numeric OpenMP::OpenMP_CXX $<TARGET_NAME_IF_EXISTS:deform_cholmod>)
deform_precompile_headers(deform_skinning ${DEFORM_PCH_EIGEN})
