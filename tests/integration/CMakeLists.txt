# Integration tests: several libraries end to end, in-process.
# calibration_sim_test: the simulator's calibration captures (calibration issue item 6) run
# through the calibration tools, against the simulator's known truth.
impasto_test(impasto_calibration_sim_test
  SOURCES calibration_sim_test.cpp
  DEPS impasto_sim impasto_calib nlohmann_json::nlohmann_json
  TIMEOUT 60)

# calibration_highlight_test: where the sphere scene puts a lamp's image (against an
# independent Fermat solution of the mirror point) and how closely FindHighlight recovers it.
impasto_test(impasto_calibration_highlight_test
  SOURCES calibration_highlight_test.cpp
  DEPS impasto_sim impasto_calib nlohmann_json::nlohmann_json
  TIMEOUT 60)

# calibration_cli_test: the whole calibration chain through the real `impasto` binary
# (simulate → calibrate lights/white/linearity → bundle → reconstruct --calibration → evaluate).
if(TARGET impasto)
  impasto_test(impasto_calibration_cli_test
    SOURCES calibration_cli_test.cpp
    DEPS impasto_archive impasto_common nlohmann_json::nlohmann_json
    TIMEOUT 180)
  target_compile_definitions(impasto_calibration_cli_test
    PRIVATE IMPASTO_CLI_PATH="$<TARGET_FILE:impasto>")
  add_dependencies(impasto_calibration_cli_test impasto)
endif()

# specular_sim_test (engineer specfix): the varnish lobe (γ, β) fitted by the estimator on a
# small simulated painting, against the simulator's truth.
impasto_test(impasto_specular_sim_test
  SOURCES specular_sim_test.cpp
  DEPS impasto_sim impasto_estimator
  TIMEOUT 60)
