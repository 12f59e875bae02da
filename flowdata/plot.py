"""Figure of one solved geometry, like the paper's flow figure (presentation layer).

(a) speed colour map and streamlines in the vessel frame, (b) the same relative to the robot
(rigid motion U + Omega x (x - x_c) subtracted), (c) stress vectors at the sensors and the
orientation line, (d) relative Fourier magnitudes m_{k,s}, k = 1..6.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flowdata.fourier import relative_magnitudes
from flowdata.vessels.straight import VesselSolution
from reprokit.files import atomic_write

__all__ = ["flow_figure"]


def flow_figure(sol: VesselSolution, psi: float, path, n_sensors: int = 30, nx: int = 90,
                ny: int = 45, title: str | None = None):
    """Write the four-panel figure of ``sol`` (orientation ``psi`` rad) to ``path``.

    The format follows the suffix (PNG if none); the file is written atomically (temporary
    file, then os.replace: :func:`reprokit.files.atomic_write`) and its path is returned.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d, xc, yc, r = sol.d, sol.x_c, sol.y_c, sol.radius
    half = 0.5 * d
    xs = np.linspace(xc - 1.5 * d / 2 - 2, xc + 1.5 * d / 2 + 2, nx)
    ys = np.linspace(-half * 0.995, half * 0.995, ny)
    X, Y = np.meshgrid(xs, ys)
    pts = np.column_stack([X.ravel(), Y.ravel()])
    inside = np.hypot(pts[:, 0] - xc, pts[:, 1] - yc) < r * 1.02
    U = np.full_like(pts, np.nan)
    U[~inside] = sol.raw.velocity(pts[~inside])
    rigid = np.column_stack([sol.vx - sol.omega * (pts[:, 1] - yc),
                             sol.vy + sol.omega * (pts[:, 0] - xc)])
    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    for a, field, lab in ((ax[0, 0], U, "(a) vessel frame"),
                          (ax[0, 1], U - rigid, "(b) robot frame")):
        ux = field[:, 0].reshape(X.shape)
        uy = field[:, 1].reshape(X.shape)
        sp = np.hypot(ux, uy)
        m = a.pcolormesh(X, Y, sp, shading="auto", cmap="viridis")
        a.streamplot(xs, ys, np.nan_to_num(ux), np.nan_to_num(uy), color="w", density=1.1,
                     linewidth=0.6, arrowsize=0.7)
        a.add_patch(plt.Circle((xc, yc), r, color="0.6", zorder=3))
        a.plot([xc, xc + r * np.cos(psi)], [yc, yc + r * np.sin(psi)], "g-", lw=2, zorder=4)
        a.set_aspect("equal")
        a.set_title(lab)
        a.set_xlabel("x (um)")
        a.set_ylabel("y (um)")
        fig.colorbar(m, ax=a, label="speed (um/s)", shrink=0.7)
    theta = 2 * np.pi * np.arange(n_sensors) / n_sensors
    phi = psi + theta
    fn, ft = sol.traction_at(phi)
    nvec = np.column_stack([np.cos(phi), np.sin(phi)])
    tvec = np.column_stack([-np.sin(phi), np.cos(phi)])
    f = fn[:, None] * nvec + ft[:, None] * tvec
    a = ax[1, 0]
    a.add_patch(plt.Circle((0, 0), r, color="0.8"))
    scale = 0.6 * r / max(np.hypot(f[:, 0], f[:, 1]).max(), 1e-300)
    a.quiver(r * nvec[:, 0], r * nvec[:, 1], f[:, 0] * scale, f[:, 1] * scale, angles="xy",
             scale_units="xy", scale=1, color="C3")
    a.plot([0, 1.6 * r * np.cos(psi)], [0, 1.6 * r * np.sin(psi)], "g-", lw=2)
    mag = np.hypot(fn, ft)
    a.set_title(f"(c) stress vectors, |f| {mag.min():.2f}-{mag.max():.2f} Pa")
    a.set_xlim(-2.2 * r, 2.2 * r)
    a.set_ylim(-2.2 * r, 2.2 * r)
    a.set_aspect("equal")
    m = relative_magnitudes(fn, ft, 6)
    a = ax[1, 1]
    k = np.arange(1, 7)
    a.bar(k - 0.18, m[:, 0], 0.36, label="normal")
    a.bar(k + 0.18, m[:, 1], 0.36, label="tangential")
    a.set_xlabel("mode k")
    a.set_ylabel("relative magnitude")
    a.set_title("(d) relative Fourier magnitudes")
    a.legend()
    fig.suptitle(title or f"d={d:g} um, y_c={yc:g} um, u={sol.u:g} um/s: v=({sol.vx:.1f}, "
                 f"{sol.vy:.1g}) um/s, omega={sol.omega:.1f} rad/s")
    fig.tight_layout()
    path = Path(path)
    try:
        return atomic_write(path, lambda p: fig.savefig(
            p, dpi=110, format=path.suffix.lstrip(".").lower() or "png"))
    finally:
        plt.close(fig)
