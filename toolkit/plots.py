"""Figures of a validation (matplotlib, Agg). Every function returns a Figure; none shows it.

Figures:

- :func:`trials_figure`: every measured trial's trace with its detected peak, and the model's
  envelope (the predicted section's response at ω_r = 0 and at ω_rmax);
- :func:`spline_torque_figure`: T_s(t) at ω_r = 0 and ω_rmax (the paper's Fig. 5 and 8);
- :func:`band_figure`: amplitude against ω_r with the measured amplitudes placed on it (Fig. 9);
- :func:`cdf_figure`: predicted CDF against the measured ECDF, the area between them shaded;
- :func:`order_statistics_figure`: predicted intervals of the min and max of n trials with the
  measured extremes and the band's ends;
- :func:`torque_trend_figure`: amplitude against engaging torque with the fits and prediction
  intervals;
- :func:`power_figure`: power against the number of trials.

:func:`to_svg` renders a Figure to SVG text fit for inlining in HTML (no XML prolog, no metadata,
no namespace URLs).
"""

from __future__ import annotations

import io
import re
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from scipy.ndimage import maximum_filter1d  # noqa: E402

COLORS = {"measured": "#c0392b", "model": "#1f5f8b", "model2": "#6a9fcb", "band": "#d6e4f0",
          "grey": "#7f7f7f", "area": "#f5b7b1"}

plt.rcParams.update({"svg.fonttype": "none", "svg.hashsalt": "clutchbench", "font.size": 9,
                     "axes.grid": True, "grid.alpha": 0.3, "figure.dpi": 100})


def _fig(w: float = 7.0, h: float = 3.6) -> tuple[Figure, plt.Axes]:
    fig = Figure(figsize=(w, h), layout="constrained")
    return fig, fig.add_subplot()


def to_svg(fig: Figure) -> str:
    """SVG text of ``fig`` for inlining in HTML5 (the HTML parser supplies the SVG namespace)."""
    buf = io.StringIO()
    fig.savefig(buf, format="svg", metadata={"Creator": None, "Date": None, "Format": None,
                                             "Type": None})
    text = buf.getvalue()
    text = text[text.index("<svg"):]
    text = re.sub(r"<metadata>.*?</metadata>", "", text, flags=re.S)
    text = re.sub(r'\s+xmlns(:\w+)?="[^"]*"', "", text)
    return text.strip()


def envelope(x: np.ndarray, dt: float, window: float = 0.05) -> np.ndarray:
    """Running max of |x| over ``window`` seconds (a peak envelope of an oscillation)."""
    size = max(1, int(round(window / dt)))
    return maximum_filter1d(np.abs(np.asarray(x, dtype=np.float64)), size=size, mode="nearest")


def trials_figure(traces: Sequence[tuple], peaks: Sequence[tuple], *,
                  model: Mapping[str, tuple] | None = None, title: str = "") -> Figure:
    """Every trial's trace, aligned at its onset, with the detected peak and the model envelope.

    Parameters
    ----------
    traces : sequence of (t, x)
        Per trial: time from the event's onset (s) and torque minus the pre-event level (N·m).
    peaks : sequence of (t_peak, x_peak)
        Per trial: the detected peak, on the same axes.
    model : mapping label -> (t, x), optional
        Predicted section torque (from rest) with t = 0 at the impact t1, e.g. at ω_r = 0 and
        ω_rmax; drawn as lines, and the envelope of the largest shaded.
    """
    fig, ax = _fig(7.0, 3.8)
    for i, (t, x) in enumerate(traces):
        ax.plot(t, x, color=COLORS["grey"], lw=0.6, alpha=0.6,
                label="measured trials (minus pre-event level)" if i == 0 else None)
    if peaks:
        tp, xp = np.asarray(peaks, dtype=np.float64).T
        ax.plot(tp, xp, "o", ms=4, color=COLORS["measured"], label="detected peaks", zorder=5)
    if model:
        biggest = None
        for j, (label, (t, x)) in enumerate(model.items()):
            ax.plot(t, x, lw=1.0, color=COLORS["model"] if j == len(model) - 1 else COLORS["model2"],
                    label=f"model {label}")
            if biggest is None or np.max(np.abs(x)) > np.max(np.abs(biggest[1])):
                biggest = (np.asarray(t), np.asarray(x))
        t, x = biggest
        env = envelope(x, float(np.median(np.diff(t))) if t.size > 1 else 1e-3)
        ax.fill_between(t, -env, env, color=COLORS["band"], alpha=0.6, lw=0,
                        label="model envelope (largest ω_r)")
    ax.set_xlabel("time from onset / impact (s)")
    ax.set_ylabel("torque (N·m)")
    ax.set_title(title or "Measured trials and the model's response")
    ax.legend(loc="upper right", fontsize=7)
    return fig


def spline_torque_figure(curves: Mapping[str, tuple], *, peaks: Mapping[str, float] | None = None,
                         title: str = "") -> Figure:
    """Helical-spline torque T_s(t) for several ω_r (the paper's Fig. 5 and 8).

    ``curves``: label -> (t in s, T_s in N·m); ``peaks``: label -> exact peak (N·m).
    """
    fig, ax = _fig()
    for j, (label, (t, ts)) in enumerate(curves.items()):
        color = COLORS["model"] if j else COLORS["model2"]
        text = label if not peaks or label not in peaks else f"{label} (peak {peaks[label]:.1f} N·m)"
        ax.plot(t, ts, lw=1.0, color=color, label=text)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("spline torque T_s (N·m)")
    ax.set_title(title or "Helical-spline torque (paper Fig. 5 and 8)")
    ax.legend(loc="upper left", fontsize=7)
    return fig


def place_on_curve(curve_x: np.ndarray, curve_y: np.ndarray, values) -> tuple[np.ndarray, np.ndarray]:
    """x where a monotone increasing curve takes each value (clamped; flag outside)."""
    v = np.asarray(values, dtype=np.float64)
    order = np.argsort(curve_y)
    x = np.interp(v, curve_y[order], curve_x[order])
    outside = (v < np.min(curve_y)) | (v > np.max(curve_y))
    return x, outside


def band_figure(omega_r: np.ndarray, curves: Mapping[str, np.ndarray], measured=None, *,
                place_on: str | None = None, title: str = "") -> Figure:
    """Amplitude against ω_r (Fig. 9) with the measured amplitudes placed on a curve.

    Parameters
    ----------
    omega_r : (n,) rad/s
    curves : mapping label -> (n,) N·m
        Amplitude of each section against ω_r.
    measured : array_like, N·m, optional
        Each is drawn at the ω_r where ``curves[place_on]`` takes its value (hollow markers at
        the ends for values outside the curve's range), and as a rug on the right.
    """
    fig, ax = _fig()
    for j, (label, y) in enumerate(curves.items()):
        ax.plot(omega_r, y, lw=1.2, color=COLORS["model"] if label == place_on else COLORS["model2"],
                ls="-" if label == place_on else "--", label=label)
    if measured is not None and len(measured):
        key = place_on or next(iter(curves))
        x, outside = place_on_curve(np.asarray(omega_r), np.asarray(curves[key]), measured)
        m = np.asarray(measured, dtype=np.float64)
        ax.plot(x[~outside], m[~outside], "o", ms=4, color=COLORS["measured"],
                label=f"measured, placed on {key}")
        if outside.any():
            ax.plot(x[outside], m[outside], "o", ms=5, mfc="none", color=COLORS["measured"],
                    label="measured, outside the curve's range")
        ax.plot(np.full(m.size, omega_r[-1] * 1.01), m, "_", ms=8, color=COLORS["measured"])
    ax.set_xlabel("ω_r (rad/s)")
    ax.set_ylabel("amplitude (N·m)")
    ax.set_title(title or "Response amplitude against ω_r (paper Fig. 9)")
    ax.legend(loc="upper left", fontsize=7)
    return fig


def cdf_figure(measured, predicted, *, title: str = "", area: float | None = None) -> Figure:
    """Predicted CDF (Monte Carlo samples) against the measured ECDF; the area between shaded."""
    x = np.sort(np.asarray(measured, dtype=np.float64))
    y = np.sort(np.asarray(predicted, dtype=np.float64))
    lo, hi = min(x[0], y[0]), max(x[-1], y[-1])
    pad = 0.03 * (hi - lo or 1.0)
    # the measured steps exactly, the predicted CDF at 400 quantiles (enough to draw; keeps the
    # SVG small), and both ends
    yq = np.quantile(y, np.linspace(0.0, 1.0, 401)) if y.size > 400 else y
    grid = np.union1d(np.concatenate([[lo - pad, hi + pad], x, yq]), [])
    F = np.searchsorted(y, grid, side="right") / y.size
    S = np.searchsorted(x, grid, side="right") / x.size
    fig, ax = _fig()
    ax.fill_between(grid, F, S, step="post", color=COLORS["area"], alpha=0.7, lw=0,
                    label="area metric" + (f" d = {area:.3g} N·m" if area is not None else ""))
    ax.step(grid, F, where="post", color=COLORS["model"], lw=1.2, label=f"predicted (m = {y.size})")
    ax.step(grid, S, where="post", color=COLORS["measured"], lw=1.2, label=f"measured (n = {x.size})")
    ax.set_xlabel("amplitude (N·m)")
    ax.set_ylabel("cumulative probability")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title or "Predicted CDF and measured ECDF")
    ax.legend(loc="lower right", fontsize=7)
    return fig


def order_statistics_figure(order_stats, *, band: tuple | None = None, title: str = "") -> Figure:
    """Predicted 95% intervals and expectations of the min and max of n trials, with the measured
    extremes (``order_stats``: :class:`toolkit.validation.OrderStatistics` or its dict)."""
    d = order_stats.to_dict() if hasattr(order_stats, "to_dict") else order_stats
    fig, ax = _fig(7.0, 2.6)
    for row, key in enumerate(("minimum", "maximum")):
        e = d[key]
        lo, hi = e["interval"]
        ax.plot([lo, hi], [row, row], color=COLORS["model"], lw=5, alpha=0.5,
                solid_capstyle="butt", label="predicted 95% interval" if row == 0 else None)
        ax.plot(e["expected"], row, "|", ms=16, mew=2, color=COLORS["model"],
                label="predicted expectation" if row == 0 else None)
        if e.get("observed") is not None:
            ax.plot(e["observed"], row, "D", ms=6, color=COLORS["measured"],
                    label="measured" if row == 0 else None)
    if band is not None:
        for j, v in enumerate(band):
            ax.axvline(v, color=COLORS["grey"], ls=":", lw=1, label="band ends" if j == 0 else None)
    ax.set_yticks([0, 1], [f"min of {d['n']}", f"max of {d['n']}"])
    ax.set_ylim(-0.7, 1.7)
    ax.set_xlabel("amplitude (N·m)")
    ax.set_title(title or "Extremes of n trials: predicted distribution and measurement")
    ax.legend(loc="center", fontsize=7, ncol=2)
    return fig


def torque_trend_figure(torque, amplitude, trend=None, *, title: str = "") -> Figure:
    """Amplitude against engaging torque, with OLS / Huber fits and prediction intervals
    (``trend``: :class:`toolkit.validation.TorqueTrend`)."""
    t = np.asarray(torque, dtype=np.float64)
    a = np.asarray(amplitude, dtype=np.float64)
    fig, ax = _fig()
    ax.plot(t, a, "o", ms=4, color=COLORS["measured"], alpha=0.8, label="measured trials")
    if trend is not None:
        rows = trend.prediction
        tl = np.array([r["torque"] for r in rows])
        ax.fill_between(tl, [r["obs_ci_lower"] for r in rows], [r["obs_ci_upper"] for r in rows],
                        color=COLORS["band"], alpha=0.7, lw=0,
                        label=f"{100 * (1 - trend.alpha):g}% prediction interval (OLS)")
        ax.plot(tl, [r["mean"] for r in rows], color=COLORS["model"], lw=1.2, label="OLS fit")
        p = trend.rlm_params
        ax.plot(tl, p["const"] + p["slope"] * tl, color=COLORS["grey"], ls="--", lw=1,
                label="robust fit (Huber)")
        if all("predicted_mean" in r for r in rows):
            ax.plot(tl, [r["predicted_mean"] for r in rows], "s-", ms=4, color=COLORS["model2"],
                    lw=1, label="model mean")
    ax.set_xlabel("engaging torque M_in (N·m)")
    ax.set_ylabel("amplitude (N·m)")
    ax.set_title(title or "Amplitude against engaging torque")
    ax.legend(loc="upper left", fontsize=7)
    return fig


def power_figure(power_results: Sequence, *, n_current: int | None = None, title: str = "") -> Figure:
    """Simulated power of the CvM test against the number of trials, one line per alternative."""
    fig, ax = _fig(7.0, 3.0)
    targets = set()
    for p in power_results:
        d = p.to_dict() if hasattr(p, "to_dict") else p
        targets.add(float(d["target"]))
        ax.plot(d["n_grid"], d["power_curve"]["cvm"], "o-", ms=3, lw=1, label=f"CvM, {d['alternative']}")
        ax.plot(d["n_grid"], d["power_curve"]["ks"], ":", lw=1, color=ax.lines[-1].get_color())
    if n_current:
        ax.axvline(n_current, color=COLORS["measured"], lw=1, ls="--", label=f"this campaign (n = {n_current})")
    for t in sorted(targets):  # the power the criteria file asks for ([power] target)
        ax.axhline(t, color=COLORS["grey"], lw=0.8, ls=":", label=f"target power {t:g}")
    ax.set_xscale("log")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("number of trials n")
    ax.set_ylabel("power (dotted: KS)")
    ax.set_title(title or "Power to detect a stated model error")
    ax.legend(loc="lower right", fontsize=7)
    return fig
