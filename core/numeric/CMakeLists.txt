# The sparse SPD solver (CHOLMOD when found, else Eigen's LDLT) and
# quadratic problems with fixed variables.
add_library(deform_numeric STATIC bisection.cpp fixed_rows.cpp spd_solver.cpp)
deform_core_library(deform_numeric)
target_link_libraries(deform_numeric
  PUBLIC deform_base Eigen3::Eigen
  PRIVATE $<TARGET_NAME_IF_EXISTS:deform_cholmod> OpenMP::OpenMP_CXX)
