# Included after every project() of shaderc's CMake build (CMAKE_PROJECT_INCLUDE, set by
# shaderc-toolchain.cmake). Once the whole tree is configured, takes out of the default build
# the SPIRV-Tools libraries that shaderc_combined does not link: the shared library (which
# SPIRV-Tools always builds, compiling every source a second time) and the reducer, linter and
# differ. None of them is installed (SKIP_SPIRV_TOOLS_INSTALL), so `install` does not need them.
# And it sets apart from the unity build the sources that clash with their batch.
include_guard(GLOBAL)

# cmake_language(DEFER) needs CMake 3.19 (Debian 12 has 3.25); an older CMake builds them all.
if(CMAKE_VERSION VERSION_LESS 3.19)
  message(STATUS "sgcloth: CMake ${CMAKE_VERSION} < 3.19, building every SPIRV-Tools library")
  return()
endif()

function(sgcloth_trim_shaderc)
  foreach(target SPIRV-Tools-shared SPIRV-Tools-reduce SPIRV-Tools-lint SPIRV-Tools-diff)
    if(TARGET ${target})
      set_target_properties(${target} PROPERTIES EXCLUDE_FROM_ALL TRUE)
    endif()
  endforeach()
  # Unity build (CMAKE_UNITY_BUILD, shaderc-toolchain.cmake): these sources define
  # anonymous-namespace names that others in their batch define too; each is compiled alone.
  set(alone
    SPIRV-Tools-static operand.cpp
    SPIRV-Tools-static spirv_reducer_options.cpp
    SPIRV-Tools-opt basic_block.cpp
    SPIRV-Tools-opt ir_context.cpp
    SPIRV-Tools-opt local_single_store_elim_pass.cpp
    SPIRV-Tools-opt mem_pass.cpp
    SPIRV-Tools-opt reduce_load_size.cpp
    SPIRV-Tools-opt local_single_block_elim_pass.cpp)
  while(alone)
    list(POP_FRONT alone target file)
    if(TARGET ${target})
      get_target_property(dir ${target} SOURCE_DIR)
      set_source_files_properties("${dir}/${file}" TARGET_DIRECTORY ${target}
        PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
    endif()
  endwhile()
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL sgcloth_trim_shaderc)
