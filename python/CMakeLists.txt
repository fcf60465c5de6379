# The Python package avmap: python/avmap/*.py beside the extension module
# _avmap, assembled in ${CMAKE_BINARY_DIR}/python/avmap (PYTHONPATH=build/python
# runs it in place); `cmake --install build --component python` installs it
# into AVMAP_PYTHON_INSTALL_DIR (default: Debian's python3 site directory for
# local packages, /usr/local/lib/python3.X/dist-packages).
# NO_EXTRAS: no link-time optimisation (the engine is in the static libraries; GCC 12 LTO gives false -Wstringop-overflow here)
pybind11_add_module(avmap_python MODULE NO_EXTRAS src/module.cpp src/convert.cpp src/bind_hmm.cpp src/bind_mappers.cpp
                    src/bind_features.cpp src/bind_pipeline.cpp src/bind_stream.cpp)
set_target_properties(avmap_python PROPERTIES OUTPUT_NAME _avmap LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/avmap)
target_link_libraries(avmap_python PRIVATE avmap::pipeline avmap::hmm avmap::io avmap::features)
target_compile_definitions(avmap_python PRIVATE AVMAP_VERSION="${PROJECT_VERSION}")

file(GLOB AVMAP_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/avmap/*.py)
# The live page of avmap.serve (python3 -m avmap.serve): its HTML, script and style, served as they are.
file(GLOB AVMAP_PYTHON_WEB CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/avmap/web/*)
set(copied)
foreach(source ${AVMAP_PYTHON_SOURCES} ${AVMAP_PYTHON_WEB})
  file(RELATIVE_PATH name ${CMAKE_CURRENT_SOURCE_DIR}/avmap ${source})
  set(target ${CMAKE_BINARY_DIR}/python/avmap/${name})
  add_custom_command(OUTPUT ${target} COMMAND ${CMAKE_COMMAND} -E copy_if_different ${source} ${target} DEPENDS ${source})
  list(APPEND copied ${target})
endforeach()
add_custom_target(avmap_python_sources ALL DEPENDS ${copied})
add_dependencies(avmap_python avmap_python_sources)

if(NOT AVMAP_PYTHON_INSTALL_DIR)
  execute_process(COMMAND ${Python_EXECUTABLE} -c "import sysconfig; print(sysconfig.get_path('platlib'))"
                  OUTPUT_VARIABLE AVMAP_PYTHON_INSTALL_DIR OUTPUT_STRIP_TRAILING_WHITESPACE)
endif()
set(AVMAP_PYTHON_INSTALL_DIR ${AVMAP_PYTHON_INSTALL_DIR} CACHE PATH "Where `cmake --install --component python` puts the avmap package")
install(TARGETS avmap_python LIBRARY DESTINATION ${AVMAP_PYTHON_INSTALL_DIR}/avmap COMPONENT python EXCLUDE_FROM_ALL)
install(FILES ${AVMAP_PYTHON_SOURCES} DESTINATION ${AVMAP_PYTHON_INSTALL_DIR}/avmap COMPONENT python EXCLUDE_FROM_ALL)
install(FILES ${AVMAP_PYTHON_WEB} DESTINATION ${AVMAP_PYTHON_INSTALL_DIR}/avmap/web COMPONENT python EXCLUDE_FROM_ALL)
