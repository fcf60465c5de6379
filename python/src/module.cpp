// avmap._avmap: the engine calls behind the Python package (python/avmap),
// one bind_… file per layer (bind_hmm, bind_mappers, bind_features,
// bind_pipeline, bind_stream) over the conversions of convert.hpp. Arrays come in as
// float64 (C or F order; anything else is converted once by pybind11), the
// GIL is released while the engine runs, and avmap::Error is raised as
// ValueError with its message.
#include "convert.hpp"

#include "avmap/kernels/error.hpp"

namespace py = pybind11;

PYBIND11_MODULE(_avmap, module) {
  module.doc() = "avmap's engine (used by the avmap package; not a public API)";
  module.attr("__version__") = AVMAP_VERSION;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const avmap::Error& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });


  avmap::python::bind_hmm(module);
  avmap::python::bind_mappers(module);
  avmap::python::bind_features(module);
  avmap::python::bind_pipeline(module);
  avmap::python::bind_stream(module);
}
