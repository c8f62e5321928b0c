"""Bus plot of a run on timed buses: each bus's load over time (10 ms windows) against its
capacity, the queued → received latency of its frames, its bus-off windows (shaded) and the
run's fault events (numbered lines, listed under the plot)."""

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hil.bus.timing.load import BusLoad


def plot_buses(
    loads: Mapping[str, BusLoad],
    events: Sequence[tuple[float, str]],
    bus_off: Mapping[str, Sequence[tuple[float, float]]],
    title: str,
    path: Path,
) -> Path:
    """`bus_off`: per bus, (start, duration) windows in seconds."""
    fig, axes = plt.subplots(
        len(loads), 2, figsize=(12, 3.2 * len(loads) + 0.25 * len(events)), dpi=100,
        squeeze=False, gridspec_kw={"width_ratios": [3, 1]},
    )  # fmt: skip
    for row, ((name, load), (ax_load, ax_latency)) in enumerate(
        zip(loads.items(), axes, strict=True)
    ):
        trace = load.trace
        ax_load.step(trace.window_start_s, 100 * trace.load, where="post", lw=0.8)
        ax_load.axhline(100, color="tab:red", lw=0.8, ls="--", label="capacity")
        for i, (start_s, duration_s) in enumerate(bus_off.get(name, ())):
            label = "bus-off" if i == 0 else None
            ax_load.axvspan(
                start_s, start_s + duration_s, color="tab:orange", alpha=0.3, label=label
            )
        for number, (time_s, _) in enumerate(events, start=1):
            ax_load.axvline(time_s, color="0.4", lw=0.8, ls=":")
            if row == 0:
                ax_load.annotate(
                    f"E{number}", (time_s, 1.0), xycoords=("data", "axes fraction"),
                    fontsize=7, va="bottom", ha="center",
                )  # fmt: skip
        flag = ", OVERLOADED" if load.overloaded else ""
        ax_load.set_title(
            f"{name}: {load.bitrate / 1e6:g} Mbit/s, load {100 * load.load:.1f}% "
            f"(offered {100 * load.offered:.1f}%){flag}; dropped {load.dropped}, "
            f"error frames {load.error_frames}",
            fontsize=9,
        )
        ax_load.set_xlabel("time (s)")
        ax_load.set_ylabel("load per 10 ms (%)")
        ax_load.set_ylim(0, max(110.0, 105 * float(trace.load.max(initial=0.0))))
        ax_load.legend(loc="lower right", fontsize=8)
        edges_us = 1e6 * trace.latency_edges_s
        if trace.latency_counts.size:  # the 0.2 % bins regrouped into 60 for the eye
            centres_us = np.sqrt(edges_us[:-1] * edges_us[1:])
            ax_latency.hist(centres_us, bins=60, weights=trace.latency_counts, color="tab:blue")
            ax_latency.axvline(load.latency_p99_s * 1e6, color="tab:red", lw=0.8)
            ax_latency.set_yscale("log")
        ax_latency.set_title(
            f"queued → received: p50 {load.latency_p50_s * 1e6:.0f}, "
            f"p99 {load.latency_p99_s * 1e6:.0f} µs",
            fontsize=9,
        )
        ax_latency.set_xlabel("latency (µs)")
        ax_latency.set_ylabel("frames")
    fig.suptitle(title, fontsize=10)
    listing = "\n".join(f"E{n}  {t:.3f} s  {text}" for n, (t, text) in enumerate(events, 1))
    bottom = 0.25 * len(events) / fig.get_figheight() + 0.02
    if events:
        fig.text(0.01, 0.01, listing, fontsize=8, va="bottom", family="monospace")
    fig.tight_layout(rect=(0, bottom, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
