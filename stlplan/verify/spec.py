"""The ``spec`` check: the scenario's STL spec has robustness >= 0 (the STL engine, used only here)."""

from __future__ import annotations

from ..errors import StlplanError
from .checker import Checker


def check_spec(chk: Checker) -> tuple[bool | None, float | None]:
    """The spec's robustness ``>= 0``: ``(spec_ok, robustness)``, ``(None, None)`` without a spec."""
    if not chk.sc.spec:
        return None, None
    from ..mission import spec_robustness

    try:
        rho = spec_robustness(chk.sc, list(chk.usable.values()))
    except StlplanError as e:
        chk.fail("spec", f"cannot evaluate the spec: {e}")
        return False, None
    if not rho >= 0:
        chk.fail("spec", f"spec {chk.sc.spec!r} is violated (robustness {rho:.4g} < 0)")
        return False, rho
    return True, rho
