# A program of your own on the installed selfview package:
#   cmake -S examples -B build/example -DCMAKE_PREFIX_PATH=<selfview's install prefix>
#   cmake --build build/example
# It links the on-line calibrator and, through it, the other product layers.
cmake_minimum_required(VERSION 3.16)
project(selfview_example LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(selfview 0.1 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs)

add_executable(track_images track_images.cpp)
target_link_libraries(track_images PRIVATE selfview::selfview_online ${OpenCV_LIBS})
target_compile_options(track_images PRIVATE -Wall -Wextra -Wpedantic)
