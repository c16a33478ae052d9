# Cut-outs: outlines traced from pictures, meshed with CGAL's Delaunay mesher
# (GPL-3.0-or-later; CGAL is included only by cgal_mesher.cpp).
find_package(CGAL 5.5 REQUIRED)
add_library(deform_cutout STATIC cutout.cpp cgal_mesher.cpp)
deform_core_library(deform_cutout)
target_link_libraries(deform_cutout PUBLIC deform_mesh PRIVATE CGAL::CGAL)
