# Image encoding and decoding: OpenImageIO loads about 260 shared libraries,
# so it stays in this library, linked only by what needs pictures.
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
find_package(ZLIB REQUIRED)
add_library(deform_image STATIC image.cpp png_strips.cpp)
deform_core_library(deform_image)
target_link_libraries(deform_image
  PUBLIC deform_base
  PRIVATE PkgConfig::OIIO ZLIB::ZLIB OpenMP::OpenMP_CXX)
