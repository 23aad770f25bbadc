# `./booth demo` kept working: tests/demo/run_demo.sh end to end at 560x420 (the smallest
# 4:3 size at which `calibrate lights` finds all four spheres, see run_demo.sh) in its own
# folder: the simulated booth's calibration captures -> `impasto calibrate` bundle ->
# impasto-fw-sim + impastod (closed-loop simulated camera, panel on a free port) -> one job to
# an archive -> renders, evaluation, dose.  Fails if any step fails, the job stalls for 120 s,
# or the archive's mean normal error exceeds 1.5° (0.76° measured; docs/calibration.md reports
# 1.10° with a CLI-made bundle at 500x400).  About 30 s on 2 cores.
find_program(IMPASTO_PYTHON3 python3)
if(TARGET impasto AND TARGET impastod AND TARGET impasto-fw-sim AND IMPASTO_PYTHON3)
  if(IMPASTO_WITH_MODBUS)
    set(_demo_panel auto)
  else()
    set(_demo_panel 0)
  endif()
  add_test(NAME booth_demo_job_to_archive_renders_and_accuracy
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_demo.sh ${CMAKE_BINARY_DIR}
            --size 560x420 --panel-port ${_demo_panel} --stall-s 120
            --max-normals-mean-deg 1.5 --out ${CMAKE_CURRENT_BINARY_DIR}/demo_test)
  set_tests_properties(booth_demo_job_to_archive_renders_and_accuracy PROPERTIES
    TIMEOUT 300 PROCESSORS 2)
endif()
