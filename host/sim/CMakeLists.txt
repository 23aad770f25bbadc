# impasto_sim: the virtual painting and rig (issue item 1) and the calibration captures
# (calibration issue item 6).  Uses render/reflection.h (header-only) for the shared physics.
impasto_library(impasto_sim
  SOURCES
    rng.cpp
    scene.cpp
    painting.cpp
    sensor.cpp
    simulate.cpp
    calib_scenes.cpp
    sphere_scene.cpp
    output.cpp
    truth.cpp
  DEPS impasto_common impasto_spectral impasto_imaging Eigen3::Eigen TBB::tbb fmt::fmt
  PRIVATE_DEPS nlohmann_json::nlohmann_json)

impasto_test(impasto_sim_test
  SOURCES
    rng_test.cpp
    simulate_test.cpp
    painting_test.cpp
    truth_test.cpp
    calib_scenes_test.cpp
  DEPS impasto_sim nlohmann_json::nlohmann_json
  TIMEOUT 60)
