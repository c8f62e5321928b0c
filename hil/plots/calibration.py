"""Calibration plot: the sweep's samples against the fitted and the datasheet envelopes (the
datasheet's only, when the fit failed)."""

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hil.calibration.sweep import Sample
from motor_models.envelope import EnvelopeParams, TorqueEnvelope


def _bounds(params: EnvelopeParams, omega: np.ndarray) -> np.ndarray:
    envelope = TorqueEnvelope([params])
    return np.array([envelope.bounds([w]) for w in omega])[:, :, 0]


def plot_calibration(
    samples: Sequence[Sample],
    fitted: EnvelopeParams | None,
    datasheet: EnvelopeParams,
    title: str,
    path: Path,
) -> Path:
    top = 1.05 * max(abs(s.speed_rad_s) for s in samples)
    omega = np.linspace(-top, top, 801)
    fig, ax = plt.subplots(figsize=(8, 5.5), dpi=110)
    curves = [(datasheet, "--", "datasheet")] + ([(fitted, "-", "fitted")] if fitted else [])
    for params, style, label in curves:
        bounds = _bounds(params, omega)
        color = "tab:orange" if label == "datasheet" else "tab:blue"
        ax.plot(omega, bounds[:, 1], style, color=color, label=label)
        ax.plot(omega, bounds[:, 0], style, color=color)
    saturated = np.array([(s.speed_rad_s, s.achieved_nm) for s in samples if s.saturated])
    reached = np.array([(s.speed_rad_s, s.achieved_nm) for s in samples if not s.saturated])
    if reached.size:
        ax.scatter(
            reached[:, 0], reached[:, 1], s=6, color="0.6", label="reached (below the limit)"
        )
    if saturated.size:
        ax.scatter(
            saturated[:, 0],
            saturated[:, 1],
            s=9,
            color="black",
            label="saturated (the limit)",
            zorder=3,
        )
    ax.axhline(0.0, color="0.4", linewidth=0.8)
    ax.axvline(0.0, color="0.4", linewidth=0.8)
    ax.set_xlabel("joint speed ω (rad/s)")
    ax.set_ylabel("joint torque τ (N·m)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
