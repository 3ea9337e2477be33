"""Unicycle rollouts under constant velocity commands, RK4 (:func:`stlplan.dynamics.rollout_commands`).

The numpy form of the same steps, ``dynamics._rollout_numpy`` with
:func:`stlplan.dynamics.rk4_step`, stays the reference: the tests compare
both.
"""

import numpy as np

from stlplan.kernels._define import kernel


@kernel("f8[:, :, ::1](f8[:, ::1], f8[:, ::1], i8, f8, f8, f8, f8, f8, f8)")
def rollout(S0, cmd, steps, h, vmin, vmax, wmax, amax, almax):  # pragma: no cover - compiled
    B = cmd.shape[0]
    out = np.empty((B, steps + 1, 5))
    h2 = 0.5 * h
    one = S0.shape[0] == 1  # one start state for every command
    for b in range(B):
        r = 0 if one else b
        x, y, th, v, w = S0[r, 0], S0[r, 1], S0[r, 2], S0[r, 3], S0[r, 4]
        cv = min(max(cmd[b, 0], vmin), vmax)
        cw = min(max(cmd[b, 1], -wmax), wmax)
        out[b, 0, 0] = x
        out[b, 0, 1] = y
        out[b, 0, 2] = th
        out[b, 0, 3] = v
        out[b, 0, 4] = w
        for k in range(steps):
            a = min(max((cv - v) / h, -amax), amax)
            al = min(max((cw - w) / h, -almax), almax)
            v2 = v + h2 * a
            w2 = w + h2 * al
            v4 = v + h * a
            w4 = w + h * al
            th2a = th + h2 * w
            th2b = th + h2 * w2
            th4 = th + h * w2
            x = x + h / 6.0 * (v * np.cos(th) + 2 * v2 * np.cos(th2a) + 2 * v2 * np.cos(th2b) + v4 * np.cos(th4))
            y = y + h / 6.0 * (v * np.sin(th) + 2 * v2 * np.sin(th2a) + 2 * v2 * np.sin(th2b) + v4 * np.sin(th4))
            th = th + h / 6.0 * (w + 4 * w2 + w4)
            v = min(max(v4, vmin), vmax)
            w = min(max(w4, -wmax), wmax)
            out[b, k + 1, 0] = x
            out[b, k + 1, 1] = y
            out[b, k + 1, 2] = th
            out[b, k + 1, 3] = v
            out[b, k + 1, 4] = w
    return out
