cmake_minimum_required(VERSION 3.16)
project(wave_stereo_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

# The pip-wheel builds of ROS 2 Jazzy export their *__rosidl_generator_py targets with the
# Python and numpy include directories of the machine that built the wheels, which do not
# exist here. Point any such non-existent include directory at this interpreter's own.
# With an apt-installed ROS the paths exist and nothing is changed.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
get_directory_property(_imported_targets IMPORTED_TARGETS)
foreach(_target IN LISTS _imported_targets)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs)
    continue()
  endif()
  set(_fixed "")
  set(_changed FALSE)
  foreach(_dir IN LISTS _dirs)
    if(NOT EXISTS "${_dir}" AND _dir MATCHES "numpy")
      list(APPEND _fixed ${Python3_NumPy_INCLUDE_DIRS})
      set(_changed TRUE)
    elseif(NOT EXISTS "${_dir}" AND _dir MATCHES "include/python3")
      list(APPEND _fixed ${Python3_INCLUDE_DIRS})
      set(_changed TRUE)
    else()
      list(APPEND _fixed "${_dir}")
    endif()
  endforeach()
  if(_changed)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/WaveLine.msg"
  "msg/WaveLineArray.msg"
  "msg/TrackedWave.msg"
  "msg/TrackedWaveArray.msg"
  "msg/HorizonLine.msg"
  "msg/MarkerObservation.msg"
  "msg/MarkerArray.msg"
  "msg/SeaState.msg"
  "msg/TruthCrest.msg"
  "msg/TruthWave.msg"
  "msg/TruthWaveArray.msg"
  "msg/TruthBow.msg"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
