# Building against ROS 2 wheels from PyPI (ros-python-wheels) instead of a full ROS install.
# Both steps are no-ops in a full ROS install (colcon, /opt/ros/jazzy).

# 1. The wheels put the ament prefix in the Python environment's root: the directory four levels
#    above the installed rosidl_generator_py package. Make CMake and ament find it.
if(NOT DEFINED ENV{AMENT_PREFIX_PATH} OR "$ENV{AMENT_PREFIX_PATH}" STREQUAL "")
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  execute_process(
    COMMAND "${Python3_EXECUTABLE}" -c
      "import pathlib, rosidl_generator_py as m; print(pathlib.Path(m.__file__).resolve().parents[4])"
    OUTPUT_VARIABLE _ros_prefix OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _ros_found)
  if(_ros_found EQUAL 0)
    message(STATUS "ROS 2 from PyPI: ament prefix ${_ros_prefix}")
    list(APPEND CMAKE_PREFIX_PATH "${_ros_prefix}")
    set(ENV{AMENT_PREFIX_PATH} "${_ros_prefix}")
  endif()
endif()

# 2. The wheels' exported targets carry the Python and NumPy include directories of their
#    manylinux build host (/opt/python/cp3XX-...), which CMake rejects as missing.
#    Call after find_package() of the message dependencies to swap in this interpreter's.
function(pypi_ros_fix_python_includes)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
  foreach(_pkg IN LISTS ARGN)
    set(_target "${_pkg}::${_pkg}__rosidl_generator_py")
    if(TARGET ${_target})
      get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
      if(_dirs MATCHES "^/opt/python/")
        set_target_properties(${_target} PROPERTIES
          INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
      endif()
    endif()
  endforeach()
endfunction()
