# A program outside this project, built against an installed consensus (tests/test_install.sh).
cmake_minimum_required(VERSION 3.25)
project(consensus_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(consensus 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE consensus::method)
