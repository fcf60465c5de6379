"""Builds the avmap package (python/avmap and its extension module _avmap) with the project's CMake build.

`pip install --no-build-isolation ./python` or `pip wheel --no-build-isolation ./python` from the repository
root: setuptools runs CMake on the repository (the build folder is build-python/ beside python/, kept between
builds; AVMAP_BUILD_DIR names another, already configured one), builds the target avmap_python and puts the
module beside the package's sources. Needs what
`scripts/install-deps.sh` installs (CMake, a C++20 compiler, Eigen, oneTBB, … and pybind11-dev, python3-dev,
python3-numpy). AVMAP_CMAKE_ARGS adds CMake options (e.g. "-DAVMAP_NATIVE=ON" for a build tuned to this
machine; the default is portable: the SIMD kernels are chosen at run time). The version is the project's
(CMakeLists.txt), and avmap.__version__ says it.
"""
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
VERSION = re.search(r"project\(avmap VERSION ([0-9.]+)", (ROOT / "CMakeLists.txt").read_text()).group(1)


class CMakeBuild(build_ext):
    """The extension from CMake (target avmap_python) instead of setuptools' compiler."""

    def build_extension(self, ext):
        # AVMAP_BUILD_DIR: a build folder already configured (e.g. build/ of scripts/build.sh), whose module is built
        # as it is configured there; otherwise build-python/, configured here.
        given = os.environ.get("AVMAP_BUILD_DIR")
        build = Path(given).resolve() if given else ROOT / "build-python"
        if not given:
            build.mkdir(exist_ok=True)
            configure = ["cmake", "-S", str(ROOT), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release", "-DAVMAP_NATIVE=OFF",
                         "-DAVMAP_BUILD_TESTS=OFF", "-DAVMAP_BUILD_BENCH=OFF", "-DAVMAP_MPI=OFF", "-DAVMAP_PYTHON=ON",
                         f"-DPython_EXECUTABLE={sys.executable}"] + shlex.split(os.environ.get("AVMAP_CMAKE_ARGS", ""))
            subprocess.run(configure, check=True)
        subprocess.run(["cmake", "--build", str(build), "--target", "avmap_python", "-j", str(os.cpu_count() or 1)], check=True)
        built = next((build / "python" / "avmap").glob("_avmap*.so"))
        target = Path(self.get_ext_fullpath(ext.name))
        target.parent.mkdir(parents=True, exist_ok=True)
        self.copy_file(str(built), str(target))


setup(
    name="avmap",
    version=VERSION,
    description="Speech-driven facial animation with cross-modal hidden Markov models (R-HMM, LMS-HMM, HMMI); "
                "hmmlearn's GaussianHMM and GMMHMM on avmap's engine",
    packages=["avmap"],
    package_dir={"avmap": "avmap"},
    package_data={"avmap": ["web/*.html", "web/*.js", "web/*.css"]},
    ext_modules=[Extension("avmap._avmap", sources=[])],
    cmdclass={"build_ext": CMakeBuild},
    python_requires=">=3.9",
    install_requires=["numpy"],
    zip_safe=False,
)
