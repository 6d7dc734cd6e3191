# Injected into every colcon CMake project via -DCMAKE_PROJECT_INCLUDE (see ros2_ws/bootstrap.sh).
#
# The ros-jazzy-* PyPI wheels were built on a manylinux host; ten of their
# `*__rosidl_generator_pyExport.cmake` files list INTERFACE_INCLUDE_DIRECTORIES under
# /opt/python/cp311-cp311/... which do not exist here, and CMake refuses to generate. This hook
# removes such missing /opt/python include dirs from imported targets once the top-level
# directory has been processed. It changes nothing outside this build tree, and is a no-op
# with a system ROS install (no such paths).
cmake_minimum_required(VERSION 3.19)

if(NOT COMMAND positioner_drop_missing_include_dirs)
  function(positioner_drop_missing_include_dirs)
    get_property(_targets DIRECTORY "${CMAKE_SOURCE_DIR}" PROPERTY IMPORTED_TARGETS)
    foreach(_target IN LISTS _targets)
      get_target_property(_dirs "${_target}" INTERFACE_INCLUDE_DIRECTORIES)
      if(NOT _dirs)
        continue()
      endif()
      set(_kept "")
      set(_dropped FALSE)
      foreach(_dir IN LISTS _dirs)
        if(_dir MATCHES "^/opt/python/" AND NOT EXISTS "${_dir}")
          set(_dropped TRUE)
        else()
          list(APPEND _kept "${_dir}")
        endif()
      endforeach()
      if(_dropped)
        set_target_properties("${_target}" PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
      endif()
    endforeach()
  endfunction()
endif()

# CMAKE_PROJECT_INCLUDE runs after each project() call; defer once per top-level project.
get_property(_positioner_hook_done GLOBAL PROPERTY POSITIONER_DROP_INCLUDE_HOOK)
if(NOT _positioner_hook_done)
  set_property(GLOBAL PROPERTY POSITIONER_DROP_INCLUDE_HOOK TRUE)
  cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL positioner_drop_missing_include_dirs)
endif()
