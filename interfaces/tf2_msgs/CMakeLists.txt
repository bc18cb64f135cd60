cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

# The geometry_msgs wheel's exported Python-generator targets carry the include path of the machine it was
# built on; point them at this interpreter's (PYTHON_INCLUDE_DIRS, passed in by scripts/dev.py).
if(DEFINED INSSIM_PYTHON_INCLUDE_DIRS)
  foreach(target IN ITEMS geometry_msgs::geometry_msgs__rosidl_generator_py std_msgs::std_msgs__rosidl_generator_py
                          builtin_interfaces::builtin_interfaces__rosidl_generator_py)
    if(TARGET ${target})
      set_property(TARGET ${target} PROPERTY INTERFACE_INCLUDE_DIRECTORIES ${INSSIM_PYTHON_INCLUDE_DIRS})
    endif()
  endforeach()
endif()

rosidl_generate_interfaces(${PROJECT_NAME} "msg/TFMessage.msg" DEPENDENCIES geometry_msgs)
ament_export_dependencies(rosidl_default_runtime)
ament_package()
