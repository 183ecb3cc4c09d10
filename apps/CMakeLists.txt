# Thin command-line programs over the library. The user-facing apps include only <gsscale/...> headers and
# link the package target gsscale::gsscale (libgsscale.so in a BUILD_SHARED_LIBS build, so the linker
# checks that they need nothing but the exported API). gsscale-golden and gsscale-bench are developer
# tools that drive internals (golden sets, stage timers, raw pipeline stages; docs/api.md): they link
# gsscale_devtools and through it gsscale, the static archive of every object.
foreach(app gsscale-info gsscale-render gsscale-train gsscale-golden gsscale-bench)
  add_executable(${app} ${app}.cpp app_common.cpp)
  target_link_libraries(${app} PRIVATE CLI11::CLI11 nlohmann_json::nlohmann_json gss_warnings)
endforeach()
target_link_libraries(gsscale-info PRIVATE gsscale::gsscale)
target_link_libraries(gsscale-render PRIVATE gsscale::gsscale)
target_link_libraries(gsscale-train PRIVATE gsscale::gsscale)
# Scale-out (--partition): the cells' driver, and the one file that calls MPI (a world of one without it).
target_sources(gsscale-train PRIVATE train_cells.cpp mpi_world.cpp)
if(GSS_HAVE_MPI)
  target_link_libraries(gsscale-train PRIVATE MPI::MPI_C)
  set_source_files_properties(mpi_world.cpp PROPERTIES COMPILE_DEFINITIONS GSS_HAVE_MPI)
endif()
target_link_libraries(gsscale-golden PRIVATE gsscale_devtools)
target_link_libraries(gsscale-bench PRIVATE gsscale_devtools)
target_sources(gsscale-bench PRIVATE bench_offload.cpp bench_offload_scene.cpp bench_machine.cpp bench_host_adam.cpp bench_device_adam.cpp bench_rows.cpp bench_stream.cpp)

# The synthetic capture generator: the gsscale::synth component (Embree).
add_executable(gsscale-synth gsscale-synth.cpp app_common.cpp)
target_link_libraries(gsscale-synth PRIVATE gsscale_synth gsscale::gsscale CLI11::CLI11 gss_warnings)

# Installed apps find an installed libgsscale.so beside them (bin/../lib).
if(BUILD_SHARED_LIBS)
  set_target_properties(gsscale-info gsscale-render gsscale-train gsscale-synth PROPERTIES
    INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
endif()
