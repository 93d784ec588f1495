# A project outside wingman that uses the installed library through find_package.
cmake_minimum_required(VERSION 3.22)
project(wingman_consumer LANGUAGES CXX)
find_package(wingman 0.1 REQUIRED)
add_executable(wingman_consumer main.cpp)
target_link_libraries(wingman_consumer PRIVATE wingman::core wingman::tuner)
target_compile_options(wingman_consumer PRIVATE -Wall -Wextra)
