# A downstream project: proves that an installed gait is usable through find_package(gait).
cmake_minimum_required(VERSION 3.22)
project(gait_downstream LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(gait REQUIRED CONFIG)
add_executable(downstream main.cpp)
target_link_libraries(downstream PRIVATE gait::gait)
