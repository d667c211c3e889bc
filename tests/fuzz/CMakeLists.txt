# libFuzzer harnesses (ENVMOTION_FUZZ=ON, clang only; cmake/envmotion_fuzz.cmake checks that).
# One executable per parser, a seed-corpus generator run at build time from ENVMOTION_DATA_DIR,
# and one ctest entry per harness (label fuzz-smoke). docs/fuzzing.md explains the rest.

set(ENVMOTION_FUZZ_SMOKE_SECONDS 20 CACHE STRING "Seconds each fuzz_smoke_<name> ctest entry fuzzes after its seeds")

# The harness library is instrumented without libFuzzer's main (fuzzer-no-link); the binaries link it.
set(_em_fuzz_common_flags -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
set(_em_fuzz_flags -fsanitize=fuzzer,address,undefined ${_em_fuzz_common_flags})
set(_em_seed_dir "${CMAKE_CURRENT_BINARY_DIR}/seeds")

# Seeds from the real data: short excerpts and tiny model / dataset files (never committed).
# A build tool, not a check: built without the fuzzer runtime (it has its own main) and without
# sanitizers (-fno-sanitize=all also undoes a sanitizer configuration's CMAKE_CXX_FLAGS; clang-asan:
# 54 -> 25 CPU s), and at -O0 (22 -> 11 CPU s; it reads a few short excerpts). The parsers it
# calls are fuzzed by the harnesses below and run instrumented in the test binaries.
add_executable(fuzz_make_seeds make_seeds.cpp)
target_link_libraries(fuzz_make_seeds PRIVATE envmotion::envmotion envmotion_project_options)
target_compile_options(fuzz_make_seeds PRIVATE -fno-sanitize=all -O0)
target_link_options(fuzz_make_seeds PRIVATE -fno-sanitize=all)
add_custom_command(
  OUTPUT "${_em_seed_dir}/stamp"
  COMMAND fuzz_make_seeds "${ENVMOTION_DATA_DIR}" "${_em_seed_dir}"
  COMMAND ${CMAKE_COMMAND} -E touch "${_em_seed_dir}/stamp"
  DEPENDS fuzz_make_seeds
  COMMENT "Writing fuzz seed corpora from ${ENVMOTION_DATA_DIR}"
  VERBATIM)
add_custom_target(fuzz_seeds ALL DEPENDS "${_em_seed_dir}/stamp")

# name | generated seed folder (under seeds/, empty for none) | committed seed folders | dictionary
set(_em_harnesses bvh pose_csv kinect_csv ntu scene_json model dataset)
set(_em_gen_bvh bvh)
set(_em_gen_pose_csv pose_csv)
set(_em_gen_kinect_csv kinect_csv)
set(_em_gen_ntu ntu)
set(_em_gen_scene_json "")
set(_em_gen_model model)
set(_em_gen_dataset dataset)
set(_em_fixed_bvh "${CMAKE_CURRENT_SOURCE_DIR}/seeds/bvh")
set(_em_fixed_pose_csv "${CMAKE_CURRENT_SOURCE_DIR}/seeds/pose_csv")
set(_em_fixed_kinect_csv "${CMAKE_CURRENT_SOURCE_DIR}/seeds/kinect_csv")
set(_em_fixed_ntu "${CMAKE_CURRENT_SOURCE_DIR}/seeds/ntu")
set(_em_fixed_scene_json "${CMAKE_CURRENT_SOURCE_DIR}/seeds/scene_json" "${PROJECT_SOURCE_DIR}/tests/data/sensor")
set(_em_fixed_model "${CMAKE_CURRENT_SOURCE_DIR}/seeds/model")
set(_em_fixed_dataset "${CMAKE_CURRENT_SOURCE_DIR}/seeds/dataset")
set(_em_dict_bvh bvh.dict)
set(_em_dict_pose_csv csv.dict)
set(_em_dict_kinect_csv csv.dict)
set(_em_dict_ntu csv.dict)
set(_em_dict_scene_json scene_json.dict)
set(_em_dict_model model.dict)
set(_em_dict_dataset dataset.dict)

# The harnesses themselves: one static library, whose files are one translation unit with
# ENVMOTION_UNITY (CI; clang-asan: the seven took 80 s of build apart, they parse and instantiate
# the same readers). Each fuzz_<name> binary links it with fuzz_entry.cpp, which defines
# LLVMFuzzerTestOneInput (and LLVMFuzzerInitialize where the harness has one) for that harness.
set(_em_harness_srcs "")
foreach(_name IN LISTS _em_harnesses)
  list(APPEND _em_harness_srcs "fuzz_${_name}.cpp")
endforeach()
add_library(fuzz_harnesses STATIC ${_em_harness_srcs})
target_link_libraries(fuzz_harnesses PRIVATE envmotion::envmotion envmotion_project_options)
target_compile_definitions(fuzz_harnesses PRIVATE ENVMOTION_FUZZ_DATA_DIR="${ENVMOTION_DATA_DIR}")
target_compile_options(fuzz_harnesses PRIVATE -fsanitize=fuzzer-no-link,address,undefined ${_em_fuzz_common_flags})
if(NOT CMAKE_BUILD_TYPE)
  target_compile_options(fuzz_harnesses PRIVATE -O1)
endif()
envmotion_build_speed(fuzz_harnesses UNITY BATCH 0)
set(_em_init_pose_csv 1)

foreach(_name IN LISTS _em_harnesses)
  set(_exe "fuzz_${_name}")
  add_executable(${_exe} fuzz_entry.cpp)
  target_link_libraries(${_exe} PRIVATE fuzz_harnesses envmotion_project_options)
  target_compile_definitions(${_exe} PRIVATE ENVMOTION_FUZZ_NAME=${_name} ENVMOTION_FUZZ_HAS_INIT=$<BOOL:${_em_init_${_name}}>)
  target_compile_options(${_exe} PRIVATE ${_em_fuzz_flags})
  target_link_options(${_exe} PRIVATE -fsanitize=fuzzer,address,undefined)
  add_dependencies(${_exe} fuzz_seeds)

  set(_corpora "")
  if(_em_gen_${_name})
    list(APPEND _corpora "${_em_seed_dir}/${_em_gen_${_name}}")
  endif()
  list(APPEND _corpora ${_em_fixed_${_name}})
  string(REPLACE ";" "|" _corpora_arg "${_corpora}")
  # For tools/fuzz.sh: line 1 the executable, line 2 the dictionary, then one seed folder per line.
  string(REPLACE ";" "\n" _corpora_lines "${_corpora}")
  file(GENERATE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/fuzz_${_name}.seeds"
       CONTENT "$<TARGET_FILE:${_exe}>\n${CMAKE_CURRENT_SOURCE_DIR}/dict/${_em_dict_${_name}}\n${_corpora_lines}\n")
  add_test(NAME fuzz_smoke_${_name}
    COMMAND ${CMAKE_COMMAND}
      -DFUZZER=$<TARGET_FILE:${_exe}>
      -DWORK=${CMAKE_CURRENT_BINARY_DIR}/smoke/${_name}
      -DCORPORA=${_corpora_arg}
      -DDICT=${CMAKE_CURRENT_SOURCE_DIR}/dict/${_em_dict_${_name}}
      -DSECONDS=${ENVMOTION_FUZZ_SMOKE_SECONDS}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/run_smoke.cmake)
  set_tests_properties(fuzz_smoke_${_name} PROPERTIES
    LABELS "fuzz-smoke"
    TIMEOUT 120
    ENVIRONMENT "ENVMOTION_DATA_DIR=${ENVMOTION_DATA_DIR}")
endforeach()
