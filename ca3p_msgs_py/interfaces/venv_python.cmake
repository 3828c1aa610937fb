# Included by the interface packages here just before ament_package().
#
# The PyPI wheels of ROS 2 Jazzy export their *__rosidl_generator_py targets with the include
# directories of the manylinux image they were built in (/opt/python/..., its NumPy's
# _core/include); the generated Python extension then fails to compile. Drop those entries from
# every imported target and add the building interpreter's Python and NumPy include directories.
# On a system ROS the exported paths exist and nothing matches /opt/python/: this is a no-op.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
get_directory_property(_ca3p_imported IMPORTED_TARGETS)
foreach(_target IN LISTS _ca3p_imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_dirs AND "${_dirs}" MATCHES "/opt/python/")
    list(FILTER _dirs EXCLUDE REGEX "^/opt/python/")
    list(APPEND _dirs ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
    list(REMOVE_DUPLICATES _dirs)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_dirs}")
  endif()
endforeach()
