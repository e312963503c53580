"""`drive.png`: paths, wheel speeds and tracking error of one `vrmap drive` run."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from robot.drivetest import DriveRecord  # noqa: E402

MIN_SPAN = 0.5
"""m: the path panel shows at least this much floor (a spin stays in one place)."""


def save_drive_figure(out: str | Path, record: DriveRecord, title: str) -> None:
    """Left: planned, odometry and true path (map, m). Right: commanded (dashed) and
    measured (solid) speed of each wheel (rad/s); below, tracking error: position (mm)
    and heading (deg), and in simulation odometry minus true position (mm)."""
    fig = plt.figure(figsize=(13, 6.5), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=(1, 1.3))
    path, speeds, error = (fig.add_subplot(grid[:, 0]), fig.add_subplot(grid[0, 1]),
                           fig.add_subplot(grid[1, 1]))
    path.plot(*record.reference[:, :2].T, color="0.6", lw=4, label="planned")
    path.plot(*record.odometry[:, :2].T, color="tab:orange", lw=1.5, label="odometry")
    if record.truth is not None:
        path.plot(*record.truth[:, :2].T, color="k", lw=1, ls="--", label="true")
    path.plot(*record.reference[0, :2], "o", color="tab:green", label="start")
    xy = np.vstack([p[:, :2] for p in (record.reference, record.odometry, record.truth)
                    if p is not None])
    centre = (xy.min(axis=0) + xy.max(axis=0)) / 2
    half = max(float(np.ptp(xy, axis=0).max()), MIN_SPAN) * 0.6
    path.set(aspect="equal", xlim=centre[0] + (-half, half), ylim=centre[1] + (-half, half),
             xlabel="x [m]", ylabel="y [m]", title="path (map frame)")
    path.legend(loc="best")
    path.grid(alpha=0.3)

    for i in range(record.commanded.shape[1]):
        colour = f"C{i}"
        speeds.plot(record.t, record.commanded[:, i], color=colour, ls="--", lw=1)
        speeds.plot(record.t, record.velocity[:, i], color=colour, lw=1.2, label=f"wheel {i}")
    if np.any(record.saturated):
        speeds.fill_between(record.t, 0, 1, where=record.saturated, color="red", alpha=0.15,
                            transform=speeds.get_xaxis_transform(), label="saturated")
    speeds.set(ylabel="wheel speed [rad/s]",
               title="wheel speeds: commanded (dashed), encoder estimate (solid)")
    speeds.legend(loc="upper right", ncol=4, fontsize="small")
    speeds.grid(alpha=0.3)

    error.plot(record.t, 1000 * record.tracking_error(), color="tab:red", label="position")
    if record.truth is not None:
        drift = np.hypot(*(record.odometry[:, :2] - record.truth[:, :2]).T)
        error.plot(record.t, 1000 * drift, color="tab:orange", lw=1, label="odometry - true")
    heading = error.twinx()
    heading.plot(record.t, np.degrees(record.heading_error()), color="tab:purple", lw=1,
                 label="heading")
    heading.set_ylabel("heading error [deg]", color="tab:purple")
    error.set(xlabel="t [s]", ylabel="position error [mm]", title="tracking error")
    error.set_ylim(bottom=0)
    lines = error.get_lines() + heading.get_lines()
    error.legend(lines, [ln.get_label() for ln in lines], loc="upper right", fontsize="small")
    error.grid(alpha=0.3)
    fig.suptitle(title)
    fig.savefig(out, format="png", dpi=110)
    plt.close(fig)
