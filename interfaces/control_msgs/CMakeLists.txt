# The part of control_msgs (ros-controls/control_msgs, jazzy branch, 5.8.x) that fts_control
# uses, for machines without an apt ROS, where no control_msgs wheel exists: scripts/setup
# builds it into .venv/. On a ROS 2 install use the distro's ros-jazzy-control-msgs instead.
cmake_minimum_required(VERSION 3.10)
project(control_msgs)

find_package(ament_cmake REQUIRED)
find_package(action_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  action/FollowJointTrajectory.action
  msg/JointComponentTolerance.msg
  msg/JointTolerance.msg
  msg/JointTrajectoryControllerState.msg
  DEPENDENCIES
    action_msgs
    builtin_interfaces
    std_msgs
    trajectory_msgs
)
# The message wheels' exported Python targets name the include directories of the machine
# that built them (/opt/python/...); CMake refuses to generate with paths that do not exist.
# Point them at this machine's Python and numpy headers.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
get_directory_property(imported_targets IMPORTED_TARGETS)
foreach(target IN LISTS imported_targets)
  if(target MATCHES "__rosidl_generator_py$")
    get_target_property(include_dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
    if(include_dirs MATCHES "/opt/python/")
      set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES
        "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
    endif()
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
