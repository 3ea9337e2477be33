"""cBOT's window objective (:meth:`stlplan.planners.cbot._Problem.window_objective`).

The objective J of a batch of rollouts (cost-to-go of the braking point,
heading against the cost-to-go's descent there, distance travelled, the
smoothness of the command and the distance to the lead) is about twenty
numpy operations on arrays of ~10 rows; here it is one loop. The numpy form,
``_Problem.window_objective_reference``, stays the reference: the tests
compare both.
"""

import math

import numpy as np

from stlplan.kernels._define import kernel


@kernel("f8[::1](f8[:, :, ::1], f8[:, ::1], f8[:, ::1], f8, f8, f8, i8, i8, b1, f8, f8, f8, f8, f8, f8, f8, f8, f8)")
def window_objective(X, Z, F, x0, y0, h, nx, ny, euclid, gx, gy, a_max, length_w, heading_w, smooth_w,
                     lead_w, lx, ly):  # pragma: no cover - compiled
    """J (B,) of rollouts X (B, S, 5) with window coordinates Z (B, 2).

    Cost-to-go: bilinear in the grid F (nx, ny) of cell ``h`` from (x0, y0) (``CostToGo``), or the
    straight distance to the goal (gx, gy) when ``euclid``. ``lead_w`` > 0: plus ``lead_w`` times
    the distance of the rollout's end to the lead's point (lx, ly)."""
    B, S = X.shape[0], X.shape[1]
    out = np.empty(B)
    for b in range(B):
        x, y, th, v = X[b, S - 1, 0], X[b, S - 1, 1], X[b, S - 1, 2], X[b, S - 1, 3]
        brake = v * abs(v) / (2.0 * a_max)  # signed: behind the robot when it reverses
        px, py = x + brake * math.cos(th), y + brake * math.sin(th)
        if euclid:
            D = math.hypot(gx - px, gy - py)
            desc = math.atan2(gy - py, gx - px)
        else:
            u = min(max((px - x0) / h, 0.0), nx - 1.000001)
            w = min(max((py - y0) / h, 0.0), ny - 1.000001)
            i, j = int(u), int(w)
            fu, fv = u - i, w - j
            f00, f10, f01, f11 = F[i, j], F[i + 1, j], F[i, j + 1], F[i + 1, j + 1]
            D = (1 - fu) * (1 - fv) * f00 + fu * (1 - fv) * f10 + (1 - fu) * fv * f01 + fu * fv * f11
            dgx = (1 - fv) * (f10 - f00) + fv * (f11 - f01)
            dgy = (1 - fu) * (f01 - f00) + fu * (f11 - f10)
            desc = math.atan2(-dgy, -dgx)
        mis = 1.0 - math.cos(th - desc)
        L = abs(brake)
        for s in range(1, S):
            L += math.hypot(X[b, s, 0] - X[b, s - 1, 0], X[b, s, 1] - X[b, s - 1, 1])
        J = D + length_w * L + heading_w * mis * min(D / 0.5, 1.0)
        zz = 0.0
        for k in range(Z.shape[1]):
            zz += Z[b, k] * Z[b, k]
        J += smooth_w * zz
        if lead_w > 0.0:
            J += lead_w * math.hypot(x - lx, y - ly)
        out[b] = J
    return out
