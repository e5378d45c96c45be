cmake_minimum_required(VERSION 3.26)
project(mgslam_core LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

# Every .cc under csrc/ belongs to the one module; bindings/ holds the only nanobind code.
file(GLOB_RECURSE MGSLAM_CORE_SOURCES CONFIGURE_DEPENDS "${CMAKE_SOURCE_DIR}/csrc/*.cc")

nanobind_add_module(_core NB_STATIC ${MGSLAM_CORE_SOURCES})
target_include_directories(_core PRIVATE "${CMAKE_SOURCE_DIR}/csrc")
target_link_libraries(_core PRIVATE OpenMP::OpenMP_CXX Eigen3::Eigen)

# Portable baseline: x86-64-v3 (AVX2 + FMA). Never -march=native (Eigen alignment crashes on
# AVX-512 hosts, see DESIGN.md). Wider SIMD is dispatched at run time inside the kernels.
set(MGSLAM_SIMD_BASELINE "x86-64-v3" CACHE STRING "gcc -march level for the native core")
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  target_compile_options(_core PRIVATE -march=${MGSLAM_SIMD_BASELINE})
  target_compile_definitions(_core PRIVATE MGSLAM_SIMD_BASELINE="${MGSLAM_SIMD_BASELINE}")
else()
  target_compile_definitions(_core PRIVATE MGSLAM_SIMD_BASELINE="generic")
endif()
target_compile_options(_core PRIVATE -O3 -fno-math-errno -Wall -Wextra -Wno-unused-parameter)

install(TARGETS _core LIBRARY DESTINATION mgslam)

# `make sanitize`: AddressSanitizer + UndefinedBehaviorSanitizer build in its own build folder
# (build/sanitize); every finding aborts the process. The Python process preloads libasan.
# float-cast-overflow is named: GCC leaves it out of -fsanitize=undefined.
option(MGSLAM_SANITIZE "build the native core with -fsanitize=address,undefined" OFF)
if(MGSLAM_SANITIZE)
  target_compile_options(_core PRIVATE -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined,float-cast-overflow
                                       -fno-sanitize-recover=all)
  target_link_options(_core PRIVATE -fsanitize=address,undefined,float-cast-overflow)
endif()
