# Geometry and numerics: no HTTP, JSON or logging. One folder per library;
# each links only what its own code needs.
#
#   base      vocabulary types: typed errors, the RGBA picture (header-only)
#   numeric   the sparse SPD solver (CHOLMOD or Eigen) and fixed-row solves
#   mesh      triangle meshes, their text formats, cotangent Laplacians,
#             decimation, point location, pins, sample shapes
#   methods   ARAP, two-step ARAP, ARAP interpolation, MLS and the baselines
#   skinning  bounded biharmonic weights, handles, linear blend skinning
#   render    rasterizing textured shapes and weight heat maps
#   image     PNG/GIF encoding and picture decoding (OpenImageIO)
#   cutout    outlines traced from pictures, meshed with CGAL (GPL)

# Common properties of the folders' static libraries.
function(deform_core_library name)
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_compile_features(${name} PUBLIC cxx_std_17)
  target_link_libraries(${name} PRIVATE deform_warnings)
  set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()

add_library(deform_base INTERFACE)
target_include_directories(deform_base INTERFACE ${PROJECT_SOURCE_DIR})
target_compile_features(deform_base INTERFACE cxx_std_17)

add_subdirectory(numeric)
add_subdirectory(mesh)
add_subdirectory(methods)
add_subdirectory(skinning)
add_subdirectory(render)
add_subdirectory(image)
add_subdirectory(cutout)

# Everything but pictures' codecs and cut-outs: what the deformation
# methods' users link.
add_library(deform_core INTERFACE)
target_link_libraries(deform_core INTERFACE
  deform_numeric deform_mesh deform_methods deform_skinning deform_render)
