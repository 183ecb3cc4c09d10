# Thin command-line programs over the library.
foreach(app gsscale-info gsscale-render gsscale-golden gsscale-bench gsscale-train)
  add_executable(${app} ${app}.cpp app_common.cpp)
  target_link_libraries(${app} PRIVATE gsscale CLI11::CLI11 nlohmann_json::nlohmann_json gss_warnings)
endforeach()
target_sources(gsscale-bench PRIVATE bench_offload_scene.cpp)

# The synthetic capture generator links Embree through gsscale_synth.
add_executable(gsscale-synth gsscale-synth.cpp app_common.cpp)
target_link_libraries(gsscale-synth PRIVATE gsscale_synth gsscale CLI11::CLI11 nlohmann_json::nlohmann_json gss_warnings)
