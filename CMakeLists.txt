# wbosc: C++17 core library (robot side), its CMake package, and the Python extension.
cmake_minimum_required(VERSION 3.22)
# The version has one source, pyproject.toml's [project] version: scikit-build-core passes it in
# (without a pre-release or dev suffix, which CMake versions cannot hold); a plain CMake build
# reads it from pyproject.toml.
if(DEFINED SKBUILD_PROJECT_VERSION)
  set(WBOSC_VERSION "${SKBUILD_PROJECT_VERSION}")
else()
  file(STRINGS "${CMAKE_CURRENT_LIST_DIR}/pyproject.toml" _wbosc_version REGEX "^version = \"[0-9]" LIMIT_COUNT 1)
  string(REGEX REPLACE "^version = \"([0-9]+(\\.[0-9]+)*).*" "\\1" WBOSC_VERSION "${_wbosc_version}")
endif()
project(wbosc VERSION ${WBOSC_VERSION} LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# Never build for the host CPU (no "march=native"): the Pinocchio/Eigen wheels use the generic ABI.

option(WBOSC_BUILD_PYTHON "Build the nanobind Python extension" ON)

# Pinocchio, Eigen and urdfdom come from the pin / cmeel-eigen / cmeel-urdfdom-headers wheels,
# which install a CMake prefix at <site-packages>/cmeel.prefix.
find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
if(NOT WBOSC_CMEEL_PREFIX)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -c
      "import sys, pathlib; print(next(str(p / 'cmeel.prefix') for p in map(pathlib.Path, sys.path) if (p / 'cmeel.prefix' / 'lib' / 'cmake' / 'pinocchio').is_dir()))"
    OUTPUT_VARIABLE WBOSC_CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _cmeel_rc)
  if(NOT _cmeel_rc EQUAL 0)
    message(FATAL_ERROR "wbosc: no cmeel.prefix with Pinocchio found on the Python path; pip install pin cmeel-eigen cmeel-urdfdom-headers")
  endif()
endif()
message(STATUS "wbosc: using cmeel prefix ${WBOSC_CMEEL_PREFIX}")
list(PREPEND CMAKE_PREFIX_PATH "${WBOSC_CMEEL_PREFIX}")
find_package(Eigen3 REQUIRED CONFIG)
find_package(pinocchio REQUIRED CONFIG)
# eiquadprog (the eiquadprog wheel, same prefix): the contact-force QP of method 2 (contact_force_qp.cpp)
find_package(eiquadprog REQUIRED CONFIG)

# Inside a wheel everything installs under <site-packages>/wbosc; a plain CMake install uses the prefix.
if(SKBUILD)
  set(WBOSC_PKG_DIR wbosc)
else()
  set(WBOSC_PKG_DIR .)
endif()

# ---------------------------------------------------------------- the C++ library (robot side)
add_library(wbosc SHARED
  cpp/src/model/robot_model.cpp
  cpp/src/control/contact_set.cpp
  cpp/src/control/task.cpp
  cpp/src/control/wbosc_controller.cpp
  cpp/src/control/contact_force_qp.cpp
  cpp/src/control/whole_body_controller.cpp
  cpp/src/control/qp_controller.cpp
  cpp/src/control/dense_qp.cpp
  cpp/src/estimation/state_estimator.cpp
  cpp/src/behavior/stand_behavior.cpp
  cpp/src/planning/phase_space_planner.cpp
  cpp/src/locomotion/walking_behavior.cpp
  cpp/src/locomotion/phase_space_stepper.cpp
  cpp/src/locomotion/dcm_stepper.cpp
  cpp/src/locomotion/planned_stepper.cpp
  cpp/src/locomotion/swing_trajectory.cpp
  cpp/src/locomotion/foothold_filter.cpp
  cpp/src/terrain/height_map.cpp
)
add_library(wbosc::wbosc ALIAS wbosc)
target_include_directories(wbosc PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
  $<INSTALL_INTERFACE:${WBOSC_PKG_DIR}/include>)
target_link_libraries(wbosc PUBLIC Eigen3::Eigen PRIVATE pinocchio::pinocchio_default pinocchio::pinocchio_parsers
                      eiquadprog::eiquadprog)
# ProxSuite (the proxsuite wheel, header-only, same prefix): the QP controller's second solver
# (dense_qp.hpp, qp_solver = "proxsuite"). Its headers only; without them the build has eiquadprog alone.
find_path(WBOSC_PROXSUITE_INCLUDE proxsuite/proxqp/dense/dense.hpp HINTS "${WBOSC_CMEEL_PREFIX}/include" NO_DEFAULT_PATH)
if(WBOSC_PROXSUITE_INCLUDE)
  message(STATUS "wbosc: ProxSuite headers in ${WBOSC_PROXSUITE_INCLUDE}")
  target_sources(wbosc PRIVATE cpp/src/control/dense_qp_proxsuite.cpp)
  target_include_directories(wbosc PRIVATE "${WBOSC_PROXSUITE_INCLUDE}")
  target_compile_definitions(wbosc PRIVATE WBOSC_WITH_PROXSUITE)
else()
  message(STATUS "wbosc: no ProxSuite headers: the QP controller builds with eiquadprog only")
endif()
# -fno-semantic-interposition: calls between the library's own functions may be inlined (they
# would otherwise go through the PLT in case another library interposes them; nothing does).
target_compile_options(wbosc PRIVATE -Wall -Wextra -fno-semantic-interposition)
target_compile_definitions(wbosc PUBLIC WBOSC_BUILD_TYPE="${CMAKE_BUILD_TYPE}")
# Installed inside the Python package: <site-packages>/wbosc/lib; Pinocchio is <site-packages>/cmeel.prefix/lib.
set_target_properties(wbosc PROPERTIES INSTALL_RPATH "$ORIGIN;$ORIGIN/../../cmeel.prefix/lib" BUILD_RPATH "${WBOSC_CMEEL_PREFIX}/lib")

include(CMakePackageConfigHelpers)
install(TARGETS wbosc EXPORT wboscTargets LIBRARY DESTINATION ${WBOSC_PKG_DIR}/lib)
install(DIRECTORY cpp/include/wbosc DESTINATION ${WBOSC_PKG_DIR}/include)
install(EXPORT wboscTargets NAMESPACE wbosc:: DESTINATION ${WBOSC_PKG_DIR}/lib/cmake/wbosc)
configure_package_config_file(cmake/wboscConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/wboscConfig.cmake
  INSTALL_DESTINATION ${WBOSC_PKG_DIR}/lib/cmake/wbosc)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/wboscConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/wboscConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/wboscConfigVersion.cmake
  DESTINATION ${WBOSC_PKG_DIR}/lib/cmake/wbosc)
install(DIRECTORY models/hume DESTINATION ${WBOSC_PKG_DIR}/models FILES_MATCHING PATTERN "*.urdf" PATTERN "*.xml" PATTERN "*.json")
# the scaling benchmark's test robots (models/legged/generate.py)
install(DIRECTORY models/legged DESTINATION ${WBOSC_PKG_DIR}/models FILES_MATCHING PATTERN "*.urdf")
# (python/wbosc/config/*.toml ships with the Python package sources)

# The git commit the package is built from, for wbosc.version (run folders and campaign summaries
# record it): its 40 hex digits, "-dirty" when tracked files differ from it; an empty file where
# the sources are no git checkout of their own (an sdist) or git is missing.
set(WBOSC_GIT_COMMIT "")
find_package(Git QUIET)
if(GIT_FOUND)
  execute_process(COMMAND "${GIT_EXECUTABLE}" rev-parse --show-toplevel HEAD
    WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}" OUTPUT_VARIABLE _git_out ERROR_QUIET
    OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _git_rc)
  string(REPLACE "\n" ";" _git_out "${_git_out}")
  list(LENGTH _git_out _git_n)
  if(_git_rc EQUAL 0 AND _git_n EQUAL 2)
    list(GET _git_out 0 _git_top)
    list(GET _git_out 1 _git_head)
    file(REAL_PATH "${_git_top}" _git_top)
    file(REAL_PATH "${CMAKE_CURRENT_SOURCE_DIR}" _src_dir)
    if(_git_top STREQUAL _src_dir AND _git_head MATCHES "^[0-9a-f]+$")
      execute_process(COMMAND "${GIT_EXECUTABLE}" status --porcelain --untracked-files=no
        WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}" OUTPUT_VARIABLE _git_dirty ERROR_QUIET RESULT_VARIABLE _git_rc)
      set(WBOSC_GIT_COMMIT "${_git_head}")
      if(NOT _git_rc EQUAL 0 OR NOT _git_dirty STREQUAL "")
        string(APPEND WBOSC_GIT_COMMIT "-dirty")
      endif()
    endif()
  endif()
endif()
message(STATUS "wbosc: version ${WBOSC_VERSION}, git commit '${WBOSC_GIT_COMMIT}'")
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/build_commit.txt" "${WBOSC_GIT_COMMIT}\n")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/build_commit.txt" DESTINATION ${WBOSC_PKG_DIR})

# ---------------------------------------------------------------- the world (links MuJoCo)
# MuJoCo's C library and headers come from the mujoco wheel (<site-packages>/mujoco).
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import mujoco, os; print(os.path.dirname(mujoco.__file__))"
  OUTPUT_VARIABLE WBOSC_MUJOCO_DIR OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _mj_rc)
if(NOT _mj_rc EQUAL 0)
  message(FATAL_ERROR "wbosc: the mujoco Python package is needed to build the world (pip install mujoco)")
endif()
file(GLOB WBOSC_MUJOCO_LIB "${WBOSC_MUJOCO_DIR}/libmujoco.so.*")
list(GET WBOSC_MUJOCO_LIB 0 WBOSC_MUJOCO_LIB)
message(STATUS "wbosc: MuJoCo ${WBOSC_MUJOCO_LIB}")
add_library(wbosc_mujoco SHARED IMPORTED)
set_target_properties(wbosc_mujoco PROPERTIES IMPORTED_LOCATION "${WBOSC_MUJOCO_LIB}"
  INTERFACE_INCLUDE_DIRECTORIES "${WBOSC_MUJOCO_DIR}/include")
add_library(wbosc_sim SHARED cpp/sim/simulation.cpp)
# Boost (headers only, from cmeel-boost, which pin depends on): the sensors' normal draws
find_package(Boost REQUIRED CONFIG)
target_link_libraries(wbosc_sim PUBLIC wbosc PRIVATE wbosc_mujoco Boost::headers)
target_compile_options(wbosc_sim PRIVATE -Wall -Wextra -fno-semantic-interposition)
set_target_properties(wbosc_sim PROPERTIES INSTALL_RPATH "$ORIGIN;$ORIGIN/../../cmeel.prefix/lib;$ORIGIN/../../mujoco"
  BUILD_RPATH "${WBOSC_CMEEL_PREFIX}/lib;${WBOSC_MUJOCO_DIR}")
install(TARGETS wbosc_sim LIBRARY DESTINATION ${WBOSC_PKG_DIR}/lib)

# ---------------------------------------------------------------- Python extension
if(WBOSC_BUILD_PYTHON)
  execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
    OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE)
  find_package(nanobind CONFIG REQUIRED)
  nanobind_add_module(_core NB_STATIC cpp/bindings/module.cpp cpp/bindings/sim_bindings.cpp)
  target_link_libraries(_core PRIVATE wbosc wbosc_sim)
  set_target_properties(_core PROPERTIES INSTALL_RPATH "$ORIGIN/lib;$ORIGIN/../cmeel.prefix/lib;$ORIGIN/../mujoco")
  install(TARGETS _core LIBRARY DESTINATION ${WBOSC_PKG_DIR})
endif()
