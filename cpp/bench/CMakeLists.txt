# Benchmark-only: TSID solving the paper's task sets on Hume, for `wbosc bench --tsid` (make bench).
# Never part of the package or its runtime. CMAKE_PREFIX_PATH: the prefix of fetch_libtsid.py
# (libtsid 1.10.0 + the libpinocchio 4.0.0 it was built against) first, then the environment's
# cmeel prefix (boost, coal, urdfdom, eiquadprog, Eigen).
cmake_minimum_required(VERSION 3.22)
project(wbosc_tsid_bench LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
find_package(tsid REQUIRED CONFIG)
find_package(pinocchio REQUIRED CONFIG)
if(NOT pinocchio_VERSION VERSION_EQUAL 4.0.0)
  message(FATAL_ERROR "libtsid 1.10.0 needs Pinocchio 4.0.0 (found ${pinocchio_VERSION} at ${pinocchio_DIR}): "
                      "put the prefix of cpp/bench/fetch_libtsid.py first in CMAKE_PREFIX_PATH")
endif()
add_executable(tsid_bench_bin tsid_bench.cpp)
set_target_properties(tsid_bench_bin PROPERTIES OUTPUT_NAME tsid_bench_bin)
target_link_libraries(tsid_bench_bin PRIVATE tsid::tsid)
# libtsid.so finds its dependencies through LD_LIBRARY_PATH (its RUNPATH is $ORIGIN): a launcher
# script sets it to the prefixes above, the TSID prefix first (its Pinocchio shadows the other).
set(TSID_BENCH_LIBRARY_PATH "")
foreach(p IN LISTS CMAKE_PREFIX_PATH)
  string(APPEND TSID_BENCH_LIBRARY_PATH "${p}/lib:")
endforeach()
file(GENERATE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/tsid_bench"
     CONTENT "#!/bin/sh\nLD_LIBRARY_PATH=\"${TSID_BENCH_LIBRARY_PATH}$LD_LIBRARY_PATH\" exec \"$<TARGET_FILE:tsid_bench_bin>\" \"$@\"\n"
     FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
