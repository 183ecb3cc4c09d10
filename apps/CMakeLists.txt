# Thin command-line programs over the library.
foreach(app gsscale-info gsscale-render gsscale-golden gsscale-bench)
  add_executable(${app} ${app}.cpp app_common.cpp)
  target_link_libraries(${app} PRIVATE gsscale CLI11::CLI11 nlohmann_json::nlohmann_json gss_warnings)
endforeach()
