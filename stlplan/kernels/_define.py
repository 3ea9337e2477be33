"""How a kernel is declared: numba-compatible Python with an explicit signature.

A module of :mod:`stlplan.kernels` declares its entry points with
:func:`kernel` and the functions they call with :data:`helper`. Both return
lazy numba dispatchers, so importing a kernel module compiles nothing: the
build (:mod:`stlplan.kernels.build`) compiles the entry points ahead of time
with their signatures, and the fallback (:func:`stlplan.kernels.load`)
compiles them just in time, with the same signatures.

Kernel modules import nothing of stlplan but this module (the build loads
them before the package is installed).
"""

import numba

#: entry point name -> (dispatcher, numba signature string), filled by :func:`kernel`
REGISTRY: dict = {}

#: decorator of the functions the entry points call (compiled with them)
helper = numba.njit(cache=True, nogil=True)

#: a helper inlined into its callers by numba (small functions in inner loops)
inline_helper = numba.njit(cache=True, nogil=True, inline="always")


def kernel(signature: str):
    """Declare an entry point with its one signature (numba's type syntax, C-contiguous arrays)."""

    def deco(fn):
        d = numba.njit(cache=True, nogil=True)(fn)
        if fn.__name__ in REGISTRY:
            raise ValueError(f"kernel {fn.__name__!r} declared twice")
        REGISTRY[fn.__name__] = (d, signature)
        return d

    return deco
