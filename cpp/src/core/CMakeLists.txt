# mvmocap::core: skeleton models, rigid transforms, body profiles, confidence and fusion.
# Depends on Eigen only (JSON is read with the header-only nlohmann-json, not a link dependency).
set(models ${PROJECT_SOURCE_DIR}/cpp/models/kinect_v2.json ${PROJECT_SOURCE_DIR}/cpp/models/azure_kinect.json)
set(embedded ${CMAKE_CURRENT_BINARY_DIR}/generated/builtin_models.cpp)
string(REPLACE ";" "|" models_arg "${models}")
add_custom_command(
  OUTPUT ${embedded}
  COMMAND ${CMAKE_COMMAND} -DOUT=${embedded} "-DFILES=${models_arg}" -P ${PROJECT_SOURCE_DIR}/cmake/EmbedModels.cmake
  VERBATIM
  DEPENDS ${models} ${PROJECT_SOURCE_DIR}/cmake/EmbedModels.cmake
  COMMENT "Embedding built-in skeleton models")

mvmocap_add_component(core skeleton.cpp geometry.cpp profile.cpp confidence.cpp fusion.cpp ${embedded})
target_link_libraries(mvmocap_core PUBLIC Eigen3::Eigen PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
# -fno-math-errno -fno-trapping-math: sqrt compiles to one instruction and branch-free loops
# vectorise (nothing here reads errno or floating-point exception flags); -fopenmp-simd: the
# reductions marked "omp simd" may be reordered (no OpenMP runtime).
target_compile_options(mvmocap_core PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-math-errno -fno-trapping-math -fopenmp-simd>)
# The batch confidence kernels once more for AVX2 (4 skeletons per vector), used where the CPU has
# it; the rest of the library stays at the baseline instruction set.
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-mavx2 MVMOCAP_COMPILER_HAS_AVX2)
if(MVMOCAP_COMPILER_HAS_AVX2 AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  target_sources(mvmocap_core PRIVATE confidence_avx2.cpp)
  set_source_files_properties(confidence_avx2.cpp PROPERTIES COMPILE_OPTIONS -mavx2)
  set_source_files_properties(confidence.cpp PROPERTIES COMPILE_DEFINITIONS MVMOCAP_HAVE_AVX2)
endif()
