# libFuzzer targets for every parser the booth reads user or network input with (README.md
# lists them and their invariants).  The host build uses GCC; these are built with clang by
# custom commands, each source compiled once (with a depfile, so header edits rebuild) and
# linked per target.  Only the parsing sources are compiled in: image files go through
# fake_image_io.cpp (a tiny stand-in format), so OpenImageIO/OpenCV code is not fuzzed here;
# the archive header target links OpenImageIO only for its ImageSpec attribute container.
find_program(IMPASTO_CLANGXX NAMES clang++ clang++-14)
set(fuzz_out ${CMAKE_BINARY_DIR}/tests/fuzz)
set(fuzz_names)

# libFuzzer's runtime ships in libclang-rt-14-dev, separately from clang itself.
set(fuzz_ok FALSE)
if(IMPASTO_CLANGXX)
  execute_process(COMMAND ${IMPASTO_CLANGXX} -print-file-name=libclang_rt.fuzzer-x86_64.a
                  OUTPUT_VARIABLE fuzz_rt OUTPUT_STRIP_TRAILING_WHITESPACE)
  if(EXISTS "${fuzz_rt}")
    set(fuzz_ok TRUE)
  else()
    set(fuzz_why "libFuzzer's runtime (libclang-rt-14-dev) not found")
  endif()
else()
  set(fuzz_why "clang++ not found")
endif()

function(impasto_fuzz_skip name)
  add_test(NAME fuzz_${name}_5s COMMAND sh -c "echo '${fuzz_why}: fuzz run skipped'; exit 77")
  set_tests_properties(fuzz_${name}_5s PROPERTIES SKIP_RETURN_CODE 77)
endfunction()

set(fuzz_flags -std=c++20 -g -O1 -fsanitize=address,undefined -fno-sanitize-recover=undefined
    -Wall -Wextra -Wno-unused-parameter -I${CMAKE_SOURCE_DIR}/host
    -I${CMAKE_CURRENT_SOURCE_DIR} -isystem /usr/include/eigen3
    -DIMPASTO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# One object per source file, shared by every target that needs it.
function(impasto_fuzz_object src out_var)
  file(RELATIVE_PATH rel ${CMAKE_SOURCE_DIR} ${src})
  string(REPLACE "/" "_" stem ${rel})
  set(obj ${fuzz_out}/obj/${stem}.o)
  # The harnesses are held to -Werror; the host sources are GCC-clean, not clang-clean.
  set(werror)
  if(rel MATCHES "^tests/fuzz/")
    set(werror -Werror)
  endif()
  if(NOT TARGET fuzzobj_${stem})
    add_custom_command(OUTPUT ${obj}
      COMMAND ${CMAKE_COMMAND} -E make_directory ${fuzz_out}/obj
      COMMAND ${IMPASTO_CLANGXX} ${fuzz_flags} ${werror} -fsanitize=fuzzer-no-link -MD -MF ${obj}.d
              -c ${src} -o ${obj}
      DEPENDS ${src}
      DEPFILE ${obj}.d
      COMMENT "Compiling ${rel} for the fuzzers (clang)"
      VERBATIM)
    add_custom_target(fuzzobj_${stem} DEPENDS ${obj})
  endif()
  set(${out_var} ${obj} PARENT_SCOPE)
endfunction()

# impasto_fuzzer(NAME SOURCES <host sources...> LIBS <-l...>): builds impasto_fuzz_NAME from
# fuzz_NAME.cpp and the sources, and registers fuzz_NAME_5s, a 5 s run from corpus/NAME.
function(impasto_fuzzer name)
  cmake_parse_arguments(F "" "" "SOURCES;LIBS" ${ARGN})
  set(bin ${fuzz_out}/bin/fuzz_${name})
  set(objs)
  foreach(src ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${name}.cpp ${F_SOURCES})
    impasto_fuzz_object(${src} obj)
    list(APPEND objs ${obj})
  endforeach()
  add_custom_command(OUTPUT ${bin}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${fuzz_out}/bin
    COMMAND ${IMPASTO_CLANGXX} -fsanitize=fuzzer,address,undefined ${objs} -o ${bin} ${F_LIBS}
    DEPENDS ${objs}
    COMMENT "Linking the ${name} fuzzer (clang)"
    VERBATIM)
  add_custom_target(impasto_fuzz_${name} ALL DEPENDS ${bin})
  add_test(NAME fuzz_${name}_5s
    COMMAND ${CMAKE_COMMAND} -DFUZZER=${bin} -DCORPUS=${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}
            -DWORK=${fuzz_out}/work/${name} -DSECONDS=5
            -P ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.cmake)
  set_tests_properties(fuzz_${name}_5s PROPERTIES TIMEOUT 120 LABELS fuzz)
  set(fuzz_names ${fuzz_names} ${name} PARENT_SCOPE)
endfunction()

set(H ${CMAKE_SOURCE_DIR}/host)
set(common_src ${H}/common/result.cpp ${H}/common/paths.cpp ${H}/common/atomic_file.cpp)
set(spectral_src ${H}/spectral/spectrum.cpp ${H}/spectral/resample.cpp ${H}/spectral/csv.cpp
    ${H}/spectral/sha256.cpp ${H}/spectral/table.cpp ${H}/spectral/library.cpp
    ${H}/spectral/colorimetry.cpp ${H}/spectral/rgb.cpp ${H}/spectral/cct_illuminants.cpp)
# The stack readers without OpenImageIO: fake_image_io.cpp stands in for image_io.cpp.
set(stack_src ${H}/imaging/stack_read.cpp ${H}/imaging/manifest_read.cpp
    ${H}/imaging/manifest_write.cpp ${H}/imaging/rti_lp.cpp ${H}/imaging/diligent.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/fake_image_io.cpp ${common_src} ${spectral_src})
set(base_libs -lfmt -lcrypto)

set(targets modbus_pdu job config mat_v5 lp_file spectral_csv rti_lp diligent manifest bundle
    archive_header)
if(NOT fuzz_ok)
  message(STATUS "Parser fuzzers: ${fuzz_why}; fuzz_*_5s tests will be skipped")
  foreach(t ${targets})
    impasto_fuzz_skip(${t})
  endforeach()
  return()
endif()

impasto_fuzzer(modbus_pdu SOURCES ${H}/io/modbus_pdu.cpp)
impasto_fuzzer(job SOURCES ${H}/daemon/spool.cpp ${common_src} LIBS ${base_libs})
impasto_fuzzer(config SOURCES ${H}/daemon/config.cpp ${H}/io/ip_network.cpp ${common_src}
               LIBS ${base_libs})
impasto_fuzzer(mat_v5 SOURCES ${H}/imaging/mat_v5.cpp ${common_src} LIBS ${base_libs} -lz)
impasto_fuzzer(lp_file SOURCES ${H}/calib/lp_file.cpp ${common_src} LIBS ${base_libs})
impasto_fuzzer(spectral_csv SOURCES ${common_src} ${spectral_src} LIBS ${base_libs})
impasto_fuzzer(rti_lp SOURCES ${stack_src} LIBS ${base_libs})
impasto_fuzzer(diligent SOURCES ${stack_src} LIBS ${base_libs})
impasto_fuzzer(manifest SOURCES ${stack_src} LIBS ${base_libs})
impasto_fuzzer(bundle SOURCES ${H}/calib/bundle.cpp ${H}/calib/lights_io.cpp
               ${H}/calib/linearity_io.cpp ${H}/calib/lp_file.cpp
               ${CMAKE_CURRENT_SOURCE_DIR}/bundle_link_stubs.cpp ${stack_src} LIBS ${base_libs})
impasto_fuzzer(archive_header SOURCES ${H}/archive/archive_header.cpp ${common_src}
               ${spectral_src} LIBS ${base_libs} -lOpenImageIO -lOpenImageIO_Util)

# For ./booth fuzz: one target that builds them all, and the list of names.
add_custom_target(impasto_fuzzers)
list(TRANSFORM fuzz_names PREPEND impasto_fuzz_ OUTPUT_VARIABLE fuzz_deps)
add_dependencies(impasto_fuzzers ${fuzz_deps})
file(WRITE ${fuzz_out}/targets.txt "")
foreach(t ${fuzz_names})
  file(APPEND ${fuzz_out}/targets.txt "${t}\n")
endforeach()
