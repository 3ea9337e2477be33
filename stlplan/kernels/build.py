"""Ahead-of-time compilation of the kernels (numba's ``pycc``), run by ``setup.py``.

:func:`extension` returns the setuptools ``Extension`` of
``stlplan.kernels._compiled``: every kernel declared in
:data:`stlplan.kernels.MODULES` exported under its name and signature, plus
``built_from()``, the :func:`stlplan.kernels.source_hash` of the sources it
was compiled from (so that an edited kernel is never run from a stale
build). Code is generated for the machine that builds it (``pip install``
builds on the machine that runs it), like numba's just-in-time code.

Why ahead of time: importing numba and loading its cached kernels costs
about a second in every new process, and compiling them on a fresh install
about 16 s; see docs/decisions/020-kernels-ahead-of-time.md.
"""

from __future__ import annotations

import importlib
import sys

__all__ = ["extension"]


def _built_from(value: int):
    # a function returning the constant (numba freezes globals read by compiled code)
    ns: dict = {}
    exec(f"def built_from():\n    return {int(value)}\n", ns)
    return ns["built_from"]


def extension(*, target_cpu: str = "host"):
    """The setuptools ``Extension`` for ``stlplan.kernels._compiled``."""
    from numba.pycc import CC
    from numba.pycc.cc import _CCExtension

    from stlplan import kernels
    from stlplan.kernels._define import REGISTRY

    for name in kernels.MODULES:
        importlib.import_module(f"stlplan.kernels.{name}")
    missing = set(kernels.KERNELS) ^ set(REGISTRY)
    if missing:
        raise RuntimeError(f"kernels declared and listed differ: {sorted(missing)}")
    cc = CC("_compiled", sys.modules[__name__])
    cc.target_cpu = target_cpu
    for name, (dispatcher, signature) in REGISTRY.items():
        cc.export(name, signature)(dispatcher.py_func)
    cc.export("built_from", "i8()")(_built_from(kernels.source_hash()))
    # setup.py's build_ext compiles the objects itself (so that a failure is not fatal);
    # pycc's own patch of distutils' build_ext would compile them a second time
    _CCExtension._distutils_monkey_patched = True
    return cc.distutils_extension()
