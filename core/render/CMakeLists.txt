# Drawing shapes into RGBA pictures: textured renders and heat maps.
add_library(deform_render STATIC
  colormap.cpp depth.cpp frames.cpp heatmap.cpp markers.cpp raster.cpp raster_support.cpp)
deform_core_library(deform_render)
target_link_libraries(deform_render PUBLIC deform_mesh PRIVATE OpenMP::OpenMP_CXX)
deform_precompile_headers(deform_render ${DEFORM_PCH_EIGEN})
