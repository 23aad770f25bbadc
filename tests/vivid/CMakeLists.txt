# The V4L2 backend against a real kernel driver: vivid, the kernel's virtual video test
# driver, inside a small QEMU x86-64 VM booted from Debian's kernel package with a busybox
# initramfs made at test time (run_vivid_vm.sh).  CTest label `vivid`.  The test skips
# (exit 77) only where the VM cannot start: no qemu-system-x86_64, no readable kernel image
# with its vivid module, no busybox or cpio.
if(NOT IMPASTO_WITH_V4L2)
  message(STATUS "vivid test not built (needs IMPASTO_WITH_V4L2)")
  return()
endif()

# The program run inside the VM: dynamically linked, its shared libraries copied into the
# initramfs (ldd); --as-needed keeps that list to what it really calls.
add_executable(impasto-vivid-check vivid_check.cpp)
target_link_libraries(impasto-vivid-check PRIVATE impasto_capture)
target_link_options(impasto-vivid-check PRIVATE -Wl,--as-needed)
set_target_properties(impasto-vivid-check PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
impasto_warnings(impasto-vivid-check)

add_test(NAME vivid_v4l2_backend_in_qemu
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_vivid_vm.sh
          $<TARGET_FILE:impasto-vivid-check> ${CMAKE_CURRENT_BINARY_DIR}/vm)
set_tests_properties(vivid_v4l2_backend_in_qemu PROPERTIES
  LABELS vivid
  SKIP_RETURN_CODE 77
  TIMEOUT 240)
