cmake_minimum_required(VERSION 3.18)

# The version comes from pyproject.toml through scikit-build-core; a plain CMake build
# (the presets) falls back to the value below.
if(NOT DEFINED SKBUILD_PROJECT_VERSION)
  set(SKBUILD_PROJECT_VERSION "0.1.0")
endif()
project(floejam_dem VERSION ${SKBUILD_PROJECT_VERSION} LANGUAGES CXX)

option(FLOEJAM_DEM_OPENMP "Build with OpenMP when the compiler supports it" ON)
option(FLOEJAM_DEM_NATIVE "Tune for the build machine's CPU (-march=native); binaries may not run elsewhere" OFF)
set(FLOEJAM_DEM_SANITIZE "" CACHE STRING "Sanitizers to enable, e.g. 'address;undefined' (empty: none)")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)

# pybind11 and Eigen both come from the Python environment doing the build (build isolation or
# not): ask the interpreter where their CMake packages live instead of relying on system copies.
if(NOT pybind11_DIR)
  execute_process(COMMAND "${Python_EXECUTABLE}" -m pybind11 --cmakedir
                  OUTPUT_VARIABLE _pybind11_dir OUTPUT_STRIP_TRAILING_WHITESPACE
                  RESULT_VARIABLE _pybind11_rc)
  if(_pybind11_rc EQUAL 0)
    set(pybind11_DIR "${_pybind11_dir}")
  endif()
endif()
find_package(pybind11 CONFIG REQUIRED)

# cmeel-eigen installs Eigen 3.4 with its CMake config under the cmeel prefix of site-packages.
execute_process(COMMAND "${Python_EXECUTABLE}" -c
                "import cmeel, sys; sys.stdout.write(cmeel.__path__[0] + '.prefix')"
                OUTPUT_VARIABLE _cmeel_prefix RESULT_VARIABLE _cmeel_rc)
if(_cmeel_rc EQUAL 0 AND EXISTS "${_cmeel_prefix}")
  list(APPEND CMAKE_PREFIX_PATH "${_cmeel_prefix}")
endif()
find_package(Eigen3 3.4 CONFIG REQUIRED)

add_library(floejam_dem_engine STATIC
  cpp/bodies/mass_properties.cpp
  cpp/contact/hooke_history_lammps.cpp
  cpp/contact/registry.cpp
  cpp/contact/seed_law.cpp
  cpp/structures/triangle_mesh.cpp
  cpp/engine/structure_contacts.cpp
  cpp/engine/pier_loads.cpp
  cpp/neighbour/size_class_grid.cpp
  cpp/engine/engine.cpp
  cpp/engine/engine_fluid.cpp
  cpp/engine/flow_field.cpp
  cpp/engine/fluid_step.cpp
  cpp/engine/body_pass_lean.cpp
  cpp/engine/body_pass_floes.cpp
  cpp/engine/remove_floes.cpp
  cpp/engine/build_info.cpp
  cpp/snapshot/engine_snapshot.cpp
)
target_include_directories(floejam_dem_engine PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/cpp"
                                                     "${CMAKE_CURRENT_BINARY_DIR}/generated")
target_link_libraries(floejam_dem_engine PUBLIC Eigen3::Eigen)
# Eigen must not vectorise differently between translation units or reorder sums: keep
# floating-point semantics strict (no -ffast-math) so results are bitwise reproducible.
target_compile_options(floejam_dem_engine PUBLIC
  $<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:-Wall -Wextra -fno-math-errno -ffp-contract=off>)
# The engine is linked into one Python module only: hidden symbols let the compiler inline and
# call internal functions directly instead of through the PLT.
set_target_properties(floejam_dem_engine PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_compile_options(floejam_dem_engine PRIVATE $<$<CXX_COMPILER_ID:GNU>:-fno-semantic-interposition>)

set(FLOEJAM_DEM_HAVE_OPENMP OFF)
if(FLOEJAM_DEM_OPENMP)
  find_package(OpenMP COMPONENTS CXX)
  if(OpenMP_CXX_FOUND)
    target_link_libraries(floejam_dem_engine PUBLIC OpenMP::OpenMP_CXX)
    set(FLOEJAM_DEM_HAVE_OPENMP ON)
  else()
    message(WARNING "FLOEJAM_DEM_OPENMP is ON but the compiler has no OpenMP: building serial")
  endif()
endif()

set(_extra_flags "")
if(FLOEJAM_DEM_NATIVE)
  target_compile_options(floejam_dem_engine PUBLIC -march=native)
  string(APPEND _extra_flags " -march=native")
endif()
if(FLOEJAM_DEM_SANITIZE)
  string(REPLACE ";" "," _san "${FLOEJAM_DEM_SANITIZE}")
  target_compile_options(floejam_dem_engine PUBLIC -fsanitize=${_san} -fno-omit-frame-pointer)
  target_link_options(floejam_dem_engine PUBLIC -fsanitize=${_san})
  string(APPEND _extra_flags " -fsanitize=${_san}")
endif()

string(TOUPPER "${CMAKE_BUILD_TYPE}" _bt)
set(FLOEJAM_DEM_CXX_FLAGS "${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_bt}} -fno-math-errno -ffp-contract=off${_extra_flags}")
string(STRIP "${FLOEJAM_DEM_CXX_FLAGS}" FLOEJAM_DEM_CXX_FLAGS)
configure_file(cpp/engine/build_config.hpp.in generated/floejam_dem_build_config.hpp @ONLY)

python_add_library(_core MODULE
  cpp/bindings/module.cpp
  cpp/bindings/geometry_bindings.cpp
  cpp/bindings/fluid_bindings.cpp
  cpp/bindings/coupling_bindings.cpp
  cpp/bindings/engine_fluid_bindings.cpp
  cpp/bindings/structure_bindings.cpp
  WITH_SOABI)
target_link_libraries(_core PRIVATE floejam_dem_engine pybind11::headers)
set_target_properties(_core PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
install(TARGETS _core DESTINATION floejam/dem)
