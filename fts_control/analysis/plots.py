"""The per-run figures, PNG: one function, used by `simulate` and `analyze` alike."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_run(trace, joint_names: tuple[str, ...], torque_limit: np.ndarray, out_dir: str | Path) -> list[Path]:
    """Write positions vs desired, errors, velocities, torques (commanded and applied),
    disturbance vs estimate, and eta; return the file paths."""
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    panels = {
        "position": [("q", trace.position, "-"), ("q_d", trace.desired_position, "--")],
        "error": [("e", trace.error, "-")],
        "velocity": [("dq", trace.velocity, "-"), ("dq_d", trace.desired_velocity, "--")],
        "torque": [("tau (commanded, unsaturated)", trace.command, ":"), ("sat(tau) (applied)", trace.applied_torque, "-")],
        "disturbance": [("d (true, eq 18)", trace.true_disturbance, "-"), ("d_hat (AFSMDO)", trace.disturbance_estimate, "--")],
        "eta": [("eta (FTSC, eq 34)", trace.eta, "-")],
    }
    units = {"position": "rad", "error": "rad", "velocity": "rad/s", "torque": "N m", "disturbance": "rad/s^2", "eta": "-"}
    written = []
    for name, series in panels.items():
        figure, axes = plt.subplots(len(joint_names), 1, sharex=True, figsize=(8, 2.6 * len(joint_names)), squeeze=False)
        for j, joint in enumerate(joint_names):
            axis = axes[j, 0]
            for label, values, style in series:
                axis.plot(trace.time, values[:, j], style, label=label, linewidth=1)
            if name == "torque" and np.isfinite(torque_limit[j]):
                axis.axhline(torque_limit[j], color="k", linewidth=0.5)
                axis.axhline(-torque_limit[j], color="k", linewidth=0.5)
                span = 1.5 * torque_limit[j]
                axis.set_ylim(-span, span)
            if name == "error":
                axis.set_yscale("symlog", linthresh=1e-3)
            axis.set_ylabel(f"{joint} [{units[name]}]")
            axis.grid(True, linewidth=0.3)
        axes[0, 0].legend(loc="upper right", fontsize=8)
        axes[-1, 0].set_xlabel("t [s]")
        figure.suptitle(name)
        figure.tight_layout()
        path = out / f"{name}.png"
        figure.savefig(path, dpi=110)
        plt.close(figure)
        written.append(path)
    return written
