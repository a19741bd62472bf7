"""Figures: one function per figure, DataFrame in, matplotlib Figure out.

SI in the data, mm and rpm only on the axes' labels.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # files only: no display on servers, CI or DVC runs

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

MM = 1e3  # m -> mm for axis labels


def trajectory_panels(trajectory: pd.DataFrame, collar_clearance: float, title: str = "") -> Figure:
    """The paper's Fig. 4 panels for one realization.

    (a) orbit of the collar centre with the collar-wall clearance circle c_0 in red;
    (b) x(t) and y(t) with the clearance as dashed lines; (c) whirl angle (black) and whirl
    speed (red); (d), (e) phase portraits x-vx and y-vy; (f) the stabilizer phase angle phi(t).

    Parameters
    ----------
    trajectory : columns t, x, y, vx, vy, theta, whirl_speed, phi (SI), as written by
        ``bha trajectory``.
    collar_clearance : c_0, m.
    """
    t = trajectory["t"].to_numpy()
    x, y = trajectory["x"].to_numpy() * MM, trajectory["y"].to_numpy() * MM
    vx, vy = trajectory["vx"].to_numpy(), trajectory["vy"].to_numpy()
    c0 = collar_clearance * MM

    fig, axes = plt.subplots(2, 3, figsize=(15, 9), layout="constrained")
    (ax_orbit, ax_xy, ax_whirl), (ax_px, ax_py, ax_phi) = axes

    ax_orbit.plot(x, y, color="black", lw=0.4)
    ring = np.linspace(0, 2 * np.pi, 361)
    ax_orbit.plot(c0 * np.sin(ring), c0 * np.cos(ring), color="red", lw=1.2, label=f"c$_0$ = {c0:.1f} mm")
    ax_orbit.set_aspect("equal")
    lim = 1.15 * max(c0, np.nanmax(np.abs(np.concatenate([x, y]))) if len(x) else c0)
    ax_orbit.set_xlim(-lim, lim)
    ax_orbit.set_ylim(-lim, lim)
    ax_orbit.set_xlabel("x (mm)")
    ax_orbit.set_ylabel("y (mm)")
    ax_orbit.set_title("(a) orbit of the collar centre")
    ax_orbit.legend(loc="upper right", fontsize=8)

    ax_xy.plot(t, x, lw=0.5, label="x")
    ax_xy.plot(t, y, lw=0.5, label="y", alpha=0.8)
    for sign in (1, -1):
        ax_xy.axhline(sign * c0, color="red", ls="--", lw=0.8)
    ax_xy.set_ylim(-lim, lim)
    ax_xy.set_xlabel("t (s)")
    ax_xy.set_ylabel("displacement (mm)")
    ax_xy.set_title("(b) displacements, clearance dashed")
    ax_xy.legend(loc="upper right", fontsize=8)

    ax_whirl.plot(t, trajectory["theta"].to_numpy(), color="black", lw=1.0)
    ax_whirl.set_xlabel("t (s)")
    ax_whirl.set_ylabel("whirl angle (rad)")
    ax_whirl.set_title("(c) whirl angle (black) and whirl speed (red)")
    ax_speed = ax_whirl.twinx()
    speed = trajectory["whirl_speed"].to_numpy()
    ax_speed.plot(t, speed, color="red", lw=0.3, alpha=0.7)
    # whirl speed spikes where the orbit passes near the centre (it is v_theta / r); clip the
    # axis to the bulk of the signal so the plateaus (forward ~Omega, backward ~-13 rad/s) read
    finite = speed[np.isfinite(speed)]
    if finite.size:
        bound = max(20.0, 1.3 * float(np.percentile(np.abs(finite), 99)))
        ax_speed.set_ylim(-bound, bound)
    ax_speed.set_ylabel("whirl speed (rad/s)", color="red")
    ax_speed.tick_params(axis="y", colors="red")

    ax_px.plot(x, vx, color="black", lw=0.3)
    ax_px.set_xlabel("x (mm)")
    ax_px.set_ylabel("vx (m/s)")
    ax_px.set_title("(d) phase portrait, X")
    ax_py.plot(y, vy, color="black", lw=0.3)
    ax_py.set_xlabel("y (mm)")
    ax_py.set_ylabel("vy (m/s)")
    ax_py.set_title("(e) phase portrait, Y")

    ax_phi.step(t, trajectory["phi"].to_numpy(), where="post", color="tab:blue", lw=0.6)
    ax_phi.set_ylim(-0.1, np.pi + 0.1)
    ax_phi.set_xlabel("t (s)")
    ax_phi.set_ylabel("phase angle phi (rad)")
    ax_phi.set_title("(f) stabilizer contact phase angle, eq. (36)")

    if title:
        fig.suptitle(title)
    return fig
