# gazecast_embed_shaders(TARGET NAME SOURCES a.comp b.comp ...)
# Compiles each GLSL compute shader with glslangValidator into the build tree as a generated
# header holding a `const uint32_t <stem>_spv[]` array, and adds the folder of those headers to
# TARGET's private include path. A shader that does not compile fails the build; nothing
# generated lands in the source tree. Headers are regenerated when a shader or one of the files
# it #includes changes (glslang writes a depfile).
function(gazecast_embed_shaders target)
  cmake_parse_arguments(S "" "" "SOURCES" ${ARGN})
  if(NOT GAZECAST_GLSLANG)
    message(FATAL_ERROR "gazecast_embed_shaders: GAZECAST_GLSLANG (glslangValidator) is not set")
  endif()
  set(out_dir ${CMAKE_CURRENT_BINARY_DIR}/generated_shaders/gazecast_shaders)
  file(MAKE_DIRECTORY ${out_dir})
  set(outputs)
  foreach(src IN LISTS S_SOURCES)
    get_filename_component(abs ${src} ABSOLUTE)
    get_filename_component(stem ${src} NAME_WE)
    set(header ${out_dir}/${stem}.spv.h)
    set(debug_flags)
    if(CMAKE_BUILD_TYPE STREQUAL "Debug")
      set(debug_flags -g)
    endif()
    add_custom_command(
      OUTPUT ${header}
      COMMAND ${GAZECAST_GLSLANG} -V --target-env vulkan1.1 ${debug_flags} --vn ${stem}_spv
              --depfile ${header}.d -o ${header} ${abs}
      DEPENDS ${abs}
      DEPFILE ${header}.d
      COMMENT "glslang: compiling ${src}"
      VERBATIM)
    list(APPEND outputs ${header})
  endforeach()
  add_custom_target(${target}_shaders DEPENDS ${outputs})
  add_dependencies(${target} ${target}_shaders)
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated_shaders)
  # The sources that #include a generated header must wait for it.
  set_source_files_properties(${outputs} PROPERTIES GENERATED TRUE)
  target_sources(${target} PRIVATE ${outputs})
endfunction()
