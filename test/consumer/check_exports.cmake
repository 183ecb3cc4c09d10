# ctest package:exports (cmake -P, shared builds): libgsscale.so (LIBRARY) exports the public API and
# nothing else of gsscale. Every dynamic symbol it defines in namespace gss belongs to a name below (the
# classes and functions of docs/api.md, "The public API"). The only other symbols are libstdc++ template
# instantiations (std::, __gnu_cxx::), which ELF exports with default visibility. A new GSS_API
# declaration must be added here and to docs/api.md. Arguments: LIBRARY, NM.
cmake_minimum_required(VERSION 3.22)  # IN_LIST
set(public
  # classes (members, typeinfo, vtable)
  Context Dataset DeviceScene Ledger Trainer Error InputError ClError OutOfDeviceMemory
  # functions
  version list_devices list_device_info choose_device colmap_camera detect_capture_format read_ply write_ply
  make_torus_scene
  make_random_scene look_at scene_bounds orbit_cameras read_image write_image upload_scene render_image
  psnr dataset_options evaluate_model write_metrics lpips_weights_path format_bytes parse_bytes residency_name
  cl_error_name recipe_schedule schedule_of set_schedule describe orbit_from_cameras set_log_sink)
execute_process(COMMAND "${NM}" -D --defined-only -C "${LIBRARY}" RESULT_VARIABLE rc OUTPUT_VARIABLE out
                ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${NM} -D ${LIBRARY} failed (${rc}): ${err}")
endif()
string(REPLACE ";" "," out "${out}")  # demangled names hold no newline, but may hold ';'
string(REPLACE "\n" ";" lines "${out}")
set(bad "")
set(count 0)
foreach(line IN LISTS lines)
  # "<address> <type> <demangled name>"
  if(NOT line MATCHES "^[0-9a-fA-F]+ [A-Za-z] (.*)$")
    continue()
  endif()
  set(name "${CMAKE_MATCH_1}")
  math(EXPR count "${count} + 1")
  string(REGEX REPLACE "^(typeinfo name for |typeinfo for |vtable for |guard variable for )" "" name "${name}")
  if(name MATCHES "^gss::([A-Za-z_0-9]+)")
    if(NOT CMAKE_MATCH_1 IN_LIST public)
      list(APPEND bad "${name}")
    endif()
  elseif(NOT name MATCHES "^(void |bool )?(std|__gnu_cxx)::")
    list(APPEND bad "${name}")
  endif()
endforeach()
if(count EQUAL 0)
  message(FATAL_ERROR "${LIBRARY} exports no symbols (or ${NM} printed none)")
endif()
if(bad)
  list(REMOVE_DUPLICATES bad)
  string(REPLACE ";" "\n  " bad "${bad}")
  message(FATAL_ERROR "${LIBRARY} exports symbols outside the public API:\n  ${bad}")
endif()
message(STATUS "${LIBRARY}: ${count} exported symbols, all of the public API or libstdc++ templates")
