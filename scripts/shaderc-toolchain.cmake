# CMake toolchain file for shaderc's bundled C++ (glslang, SPIRV-Tools, shaderc), which the
# shaderc-sys crate builds from source once per clean target directory (Debian 12's
# libshaderc-dev cannot be linked). `.cargo/config.toml` hands it to the cmake crate through
# CMAKE_TOOLCHAIN_FILE, so `cargo build`, `cargo clippy` and `cargo test` share one build.
#
# sgcloth runs shaderc only inside build.rs, to compile its few compute shaders, so the time
# to build shaderc matters and its speed at run time does not:
# - C and C++ are compiled without optimisation or debug info, instead of CMake's Release
#   `-O3` (shaderc-sys always asks for Release);
# - the targets shaderc_combined does not need are left out of the build (shaderc-trim.cmake);
# - every library is a unity build (batches of 8 sources compiled as one): the headers, which
#   most of the compile time at -O0 parses, are parsed once per batch. The few sources that
#   clash with their batch are compiled alone (shaderc-trim.cmake). 2 min instead of 6 on 2
#   cores.

set(CMAKE_C_FLAGS_RELEASE "-O0 -DNDEBUG" CACHE STRING "shaderc: build speed over run speed")
set(CMAKE_CXX_FLAGS_RELEASE "-O0 -DNDEBUG" CACHE STRING "shaderc: build speed over run speed")
set(SHADERC_SKIP_EXAMPLES ON CACHE BOOL "shaderc: no examples")
set(SKIP_SPIRV_TOOLS_INSTALL ON CACHE BOOL "shaderc: only shaderc_combined is installed")
set(SKIP_GLSLANG_INSTALL ON CACHE BOOL "shaderc: only shaderc_combined is installed")
# The clashing sources are set apart by shaderc-trim.cmake, which needs CMake 3.19.
if(NOT CMAKE_VERSION VERSION_LESS 3.19)
  set(CMAKE_UNITY_BUILD ON CACHE BOOL "shaderc: unity build")
endif()
set(CMAKE_PROJECT_INCLUDE "${CMAKE_CURRENT_LIST_DIR}/shaderc-trim.cmake")
