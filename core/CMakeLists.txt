# Geometry and numerics: no HTTP, JSON or logging.
add_library(deform_core STATIC
  arap.cpp
  arap_interpolation.cpp
  baselines.cpp
  bbw.cpp
  colormap.cpp
  cotangent.cpp
  decimate.cpp
  handles.cpp
  heatmap.cpp
  lbs.cpp
  locator.cpp
  mesh.cpp
  mesh_io.cpp
  mls.cpp
  pin_roles.cpp
  pins.cpp
  raster.cpp
  shapes.cpp
  spd_solver.cpp
  two_step_arap.cpp
)
target_include_directories(deform_core PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_features(deform_core PUBLIC cxx_std_17)
target_link_libraries(deform_core
  PUBLIC Eigen3::Eigen
  PRIVATE OpenMP::OpenMP_CXX deform_warnings $<TARGET_NAME_IF_EXISTS:deform_cholmod>)
set_target_properties(deform_core PROPERTIES POSITION_INDEPENDENT_CODE ON)

# Image encoding and decoding: OpenImageIO loads about 260 shared libraries,
# so it stays in this library, linked only by what needs pictures.
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
find_package(ZLIB REQUIRED)
add_library(deform_image STATIC image.cpp png_strips.cpp)
target_include_directories(deform_image PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_features(deform_image PUBLIC cxx_std_17)
target_link_libraries(deform_image PUBLIC deform_core
  PRIVATE PkgConfig::OIIO ZLIB::ZLIB OpenMP::OpenMP_CXX deform_warnings)
set_target_properties(deform_image PROPERTIES POSITION_INDEPENDENT_CODE ON)

# Cut-outs: outlines traced from pictures, meshed with CGAL's Delaunay mesher
# (GPL-3.0-or-later; CGAL is included only by cgal_mesher.cpp).
find_package(CGAL 5.5 REQUIRED)
add_library(deform_cutout STATIC cutout.cpp cgal_mesher.cpp)
target_include_directories(deform_cutout PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_features(deform_cutout PUBLIC cxx_std_17)
target_link_libraries(deform_cutout PUBLIC deform_core PRIVATE CGAL::CGAL deform_warnings)
set_target_properties(deform_cutout PROPERTIES POSITION_INDEPENDENT_CODE ON)
