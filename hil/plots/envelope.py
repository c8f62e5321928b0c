"""Four-quadrant torque-speed plot of a motor: peak and continuous envelopes."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from motor_models.envelope import TorqueEnvelope
from motor_models.spec import MotorSpec


def plot_envelope(
    spec: MotorSpec, path: Path, extra_points: tuple[np.ndarray, np.ndarray] | None = None
) -> Path:
    """Write a PNG of the envelope; `extra_points` (omega, tau) are drawn as measured points."""
    envelope = TorqueEnvelope([spec.envelope])
    omega = spec.envelope.speed_grid(801)
    peak = np.array([envelope.bounds([w]) for w in omega])[:, :, 0]
    cont = np.array([envelope.continuous_bounds([w]) for w in omega])[:, :, 0]
    fig, ax = plt.subplots(figsize=(8, 5.5), dpi=110)
    ax.fill_between(omega, peak[:, 0], peak[:, 1], color="tab:blue", alpha=0.12)
    ax.plot(omega, peak[:, 1], color="tab:blue", label="peak")
    ax.plot(omega, peak[:, 0], color="tab:blue")
    ax.plot(omega, cont[:, 1], color="tab:orange", linestyle="--", label="continuous")
    ax.plot(omega, cont[:, 0], color="tab:orange", linestyle="--")
    if extra_points is not None:
        ax.scatter(*extra_points, s=8, color="black", label="measured", zorder=3)
    ax.axhline(0.0, color="0.4", linewidth=0.8)
    ax.axvline(0.0, color="0.4", linewidth=0.8)
    top = 1.15 * float(np.max(np.abs(peak)))
    ax.set_ylim(-top, top)
    for x, y, text in (
        (0.75, 0.9, "I motoring"),
        (0.05, 0.9, "II braking"),
        (0.05, 0.06, "III motoring"),
        (0.75, 0.06, "IV braking"),
    ):
        ax.text(x, y, text, transform=ax.transAxes, color="0.35")
    ax.set_xlabel("joint speed ω (rad/s)")
    ax.set_ylabel("joint torque τ (N·m)")
    ax.set_title(f"{spec.name}: torque-speed envelope (gear {spec.gear_ratio:g}:1)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
