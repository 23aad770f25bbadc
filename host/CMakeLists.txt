# Host libraries, lowest first.  Each folder is one library (impasto_<folder>) plus its test
# binary; see README.md for what depends on what.
foreach(dir common spectral imaging archive render sim estimator calib rig capture io daemon cli)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
