"""Calibration plot: the sweep's samples against the fitted and the datasheet envelopes (the
datasheet's only, when the fit failed). With a fit, a sample is drawn at its winding torque
(transducer reading − zero + friction) and coloured by the limit that bound it; without one, at
its raw transducer reading. The legend sits outside the axes, clear of the data."""

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hil.calibration.fit import Fit
from hil.calibration.limits import CURRENT_LIMIT, NOT_BOUND, THERMAL, VOLTAGE_LINE_BOUND
from hil.calibration.sample import Sample
from motor_models.envelope import EnvelopeParams, TorqueEnvelope

_STYLE = {
    CURRENT_LIMIT: ("black", 10),
    VOLTAGE_LINE_BOUND: ("tab:green", 10),
    THERMAL: ("tab:red", 14),
    NOT_BOUND: ("0.65", 6),
}


def _bounds(params: EnvelopeParams, omega: np.ndarray) -> np.ndarray:
    envelope = TorqueEnvelope([params])
    return np.array([envelope.bounds([w]) for w in omega])[:, :, 0]


def _points(samples: Sequence[Sample], fit: Fit | None) -> dict[str, np.ndarray]:
    """(ω, τ) per label: bound-by labels with a fit, saturated or not without one."""
    if fit is None:
        labels = [CURRENT_LIMIT if s.saturated else NOT_BOUND for s in samples]
        torque = [s.shaft_nm for s in samples]
    else:
        labels = list(fit.bound_by)
        f = fit.friction
        torque = [s.shaft_nm - f.transducer_zero_nm + f.torque_nm(s.speed_rad_s) for s in samples]
    points = {}
    for label in _STYLE:
        chosen = [
            (s.speed_rad_s, t)
            for s, t, x in zip(samples, torque, labels, strict=True)
            if x == label
        ]
        if chosen:
            points[label] = np.array(chosen)
    return points


def plot_calibration(
    samples: Sequence[Sample],
    fit: Fit | None,
    datasheet: EnvelopeParams,
    title: str,
    path: Path,
) -> Path:
    top = 1.05 * max(abs(s.speed_rad_s) for s in samples)
    omega = np.linspace(-top, top, 801)
    fig, ax = plt.subplots(figsize=(10, 5.5), dpi=110)
    curves = [(datasheet, "--", "datasheet")]
    if fit is not None:
        curves.append((fit.envelope, "-", "fitted"))
    for params, style, label in curves:
        bounds = _bounds(params, omega)
        color = "tab:orange" if label == "datasheet" else "tab:blue"
        ax.plot(omega, bounds[:, 1], style, color=color, label=label)
        ax.plot(omega, bounds[:, 0], style, color=color)
    for label, xy in _points(samples, fit).items():
        color, size = _STYLE[label]
        name = f"bound by {label}" if label != NOT_BOUND else "reached (below the limit)"
        ax.scatter(xy[:, 0], xy[:, 1], s=size, color=color, label=name, zorder=3)
    ax.axhline(0.0, color="0.4", linewidth=0.8)
    ax.axvline(0.0, color="0.4", linewidth=0.8)
    ax.set_xlabel("joint speed ω (rad/s)")
    ax.set_ylabel("winding torque τ (N·m)" if fit else "transducer reading (N·m)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
