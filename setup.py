"""Build hook of stlplan: the ahead-of-time compiled kernels (the rest of the metadata is pyproject.toml).

``stlplan.kernels._compiled`` is built by numba's ``pycc`` from the kernel
sources in stlplan/kernels/ (:mod:`stlplan.kernels.build`). A build that
fails (no C compiler, say) is not fatal: the package then compiles the same
kernels just in time with numba on first use. ``STLPLAN_REQUIRE_COMPILED=1``
makes such a failure an error.
"""

import os
import sys

from setuptools import setup
from setuptools.command.build_ext import build_ext

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

_REQUIRED = os.environ.get("STLPLAN_REQUIRE_COMPILED", "") not in ("", "0")


def _warn(msg):
    print(f"stlplan: warning: {msg}; numba will compile the kernels on first use instead", file=sys.stderr)


class BuildKernels(build_ext):
    """build_ext that compiles pycc's objects first and survives a failed kernel build."""

    failed: set = set()

    def build_extension(self, ext):
        prepare = getattr(ext, "_prepare_object_files", None)
        try:
            if prepare is not None:
                prepare(self)  # numba compiles the kernels to object files
            super().build_extension(ext)  # the C glue, then the link
        except Exception as e:  # noqa: BLE001 - any failure leaves the just-in-time path
            if _REQUIRED:
                raise
            _warn(f"the compiled kernels could not be built ({type(e).__name__}: {e})")
            self.failed.add(ext.name)

    def get_outputs(self):  # what was not built is not installed
        return [p for p in super().get_outputs() if not self._is_failed(p)]

    def get_output_mapping(self):
        return {k: v for k, v in super().get_output_mapping().items() if not self._is_failed(k)}

    def copy_extensions_to_source(self):
        built = [e for e in self.extensions if e.name not in self.failed]
        self.extensions, all_ = built, self.extensions
        try:
            super().copy_extensions_to_source()
        finally:
            self.extensions = all_

    def _is_failed(self, path):
        return any(self.get_ext_filename(n) in str(path).replace(os.sep, "/") for n in self.failed)


def _extensions():
    try:
        from stlplan.kernels.build import extension

        return [extension()]
    except Exception as e:  # noqa: BLE001
        if _REQUIRED:
            raise
        _warn(f"cannot set up the compiled kernels ({type(e).__name__}: {e})")
        return []


setup(ext_modules=_extensions(), cmdclass={"build_ext": BuildKernels})
