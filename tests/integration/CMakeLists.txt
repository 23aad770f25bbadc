# Integration tests: several libraries end to end, in-process.
# calibration_sim_test: the simulator's calibration captures (calibration issue item 6) run
# through the calibration tools, against the simulator's known truth.
impasto_test(impasto_calibration_sim_test
  SOURCES calibration_sim_test.cpp
  DEPS impasto_sim impasto_calib nlohmann_json::nlohmann_json
  TIMEOUT 60)

# specular_sim_test (engineer specfix): the varnish lobe (γ, β) fitted by the estimator on a
# small simulated painting, against the simulator's truth.
impasto_test(impasto_specular_sim_test
  SOURCES specular_sim_test.cpp
  DEPS impasto_sim impasto_estimator
  TIMEOUT 60)
