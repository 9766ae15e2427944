# A plugin written outside the rhecs tree, exactly as a user would: find the installed package,
# add a plugin. Built by the out_of_tree_plugin test against a temporary install.
cmake_minimum_required(VERSION 3.22)
project(my_rhecs_plugin LANGUAGES CXX)
find_package(rhecs REQUIRED)
rhecs_add_plugin(my_plugin SOURCES offset.cpp)
