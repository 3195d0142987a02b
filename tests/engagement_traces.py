"""Labelled synthetic torque-meter recordings of SSS-clutch engagements, with known truth.

Used by ``tests/test_events.py``, ``scripts/detection_accuracy.py`` and
``benchmarks/bench_events.py`` (import it with ``tests/`` on ``sys.path``).

Shape of one engagement (after the paper's Fig. 12, Sect. 3.2): before the engagement the torque
meter between the clutch's driven end and the gearbox reads about zero; at the engagement it
steps to a new level (the share of the load the engaging motor takes over) with a decaying
10-50 Hz oscillation on top; the impact lasts about 0.15 s. With ``tau = t - onset >= 0``::

    y(tau) = L + exp(-s tau) (a cos(w tau) + b sin(w tau)),   a = -(1 - jump) L,
    b = s a / w + c L

so ``y(0) = jump * L`` (``jump = 0``: a response from rest with zero initial slope, the free
response of a lightly damped mode; ``jump > 0``: part of the step is instantaneous) and the
envelope falls to 10 % after ``impact`` seconds (``s = ln 10 / impact``). The whole shape is then
scaled so that its peak amplitude ``max |y|`` is the requested amplitude. After ``hold`` seconds at
the new level the load is taken off by a slow raised-cosine ramp (``ramp`` seconds), which is
not an engagement and must not be detected as one.

Disturbances: white Gaussian noise (``noise``, N·m RMS), 50 Hz mains hum (``hum``, N·m
amplitude), slow drift (``drift``, N·m amplitude of a 900 s sine plus a linear trend of the same
size over the record), single-sample glitches (``glitches`` of them, 15-60 noise RMS or at least
3 N·m), NaN dropouts (``dropouts`` runs of 5-40 samples, kept away from the impacts unless
``dropouts_in_events``).

Truth is computed on the noise-free trace, over the same window the detector uses (``window``
seconds from the last sample before the onset, which is at the pre level), through
:func:`ingest.amplitude`, with ``pre = 0`` and ``post = L`` exactly.

SNR of an event, as used in the docs and the accuracy table::

    snr_db = 20 log10(amplitude_peak / noise_rms),   noise_rms = sqrt(noise**2 + hum**2 / 2)
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd

from ingest.amplitude import amplitude
from ingest.recording import Recording

#: Speed of the driven side before engagement, rad/s (assumed: 1000 r/min on the clutch shaft,
#: inside the 4000 r/min of the engaging motor, Table 3).
DRIVEN_SPEED = 104.72


@dataclasses.dataclass(frozen=True)
class Trace:
    """A synthetic recording and its truth (one row per engagement)."""

    recording: Recording
    truth: pd.DataFrame
    clean: np.ndarray  # noise-free torque, N·m
    noise_rms: float  # N·m, white noise and hum together
    glitch_index: np.ndarray  # sample indices of the single-sample glitches


def transient(tau, *, level, frequency, impact, jump=0.0, c=0.0):
    """Unscaled engagement shape ``y(tau)`` (zero for ``tau < 0``), see the module docstring."""
    tau = np.asarray(tau, dtype=np.float64)
    s = math.log(10.0) / impact
    w = 2.0 * math.pi * frequency
    a = -(1.0 - jump) * level
    b = s * a / w + c * level
    y = level + np.exp(-s * np.maximum(tau, 0.0)) * (a * np.cos(w * tau) + b * np.sin(w * tau))
    return np.where(tau >= 0.0, y, 0.0)


def random_shapes(n: int, rng: np.random.Generator, amplitudes=(5.0, 60.0)) -> pd.DataFrame:
    """Random engagement shapes within the ranges of the issue (Fig. 12): 10-50 Hz, 0.1-0.2 s."""
    return pd.DataFrame({
        "amplitude": rng.uniform(*amplitudes, n),  # N·m, peak amplitude
        "frequency": rng.uniform(10.0, 50.0, n),  # Hz
        "impact": rng.uniform(0.10, 0.20, n),  # s, envelope down to 10 %
        # not used by engagement_trace (the level / peak ratio follows from jump, c and the
        # decay); still drawn so that the random stream, and the seeded tables, stay the same
        "level_fraction": rng.uniform(0.25, 0.6, n),
        "jump": rng.uniform(0.0, 0.5, n),
        # initial slope c L w of the same sign as the level: the torque rises at engagement (a
        # jump followed at once by a fall the other way is, at 1 kHz, a single-sample glitch)
        "c": rng.uniform(0.0, 0.5, n),
        "sign": np.ones(n),
    })


def engagement_trace(
    onsets,
    shapes: pd.DataFrame,
    *,
    duration: float,
    rate: float = 1000.0,
    noise: float = 0.1,
    hum: float = 0.0,
    drift: float = 0.0,
    glitches: int = 0,
    dropouts: int = 0,
    dropouts_in_events: bool = False,
    speeds: bool = True,
    hold: float = 4.0,
    ramp: float = 3.0,
    window: float = 0.5,
    clip: float | None = None,
    seed: int = 0,
) -> Trace:
    """A recording with engagements at ``onsets`` (s) shaped by the rows of ``shapes``.

    Parameters
    ----------
    onsets : sequence of float, s
    shapes : DataFrame with columns of :func:`random_shapes` (one row per onset)
    duration : s
    rate : Hz (Table 3: 1000)
    noise : N·m RMS of the white noise
    hum : N·m amplitude of the 50 Hz hum
    drift : N·m, size of the slow drift
    glitches, dropouts : how many single-sample glitches and NaN runs
    clip : N·m, sensor range; samples beyond are clipped to it (flat tops)
    window : s, window over which the truth amplitudes are computed (as the detector's)
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration * rate))
    t = np.arange(n) / rate
    onsets = np.asarray(onsets, dtype=np.float64)
    clean = np.zeros(n)
    rows = []
    win = int(round(window * rate))
    for t0, shape in zip(onsets, shapes.itertuples(index=False)):
        i0 = int(np.ceil(t0 * rate - 1e-9))
        seg = slice(i0, min(n, i0 + int((hold + ramp + 1.0) * rate)))
        tau = t[seg] - t0
        raw = transient(tau, level=1.0, frequency=shape.frequency, impact=shape.impact,
                        jump=shape.jump, c=shape.c)
        scale = shape.sign * shape.amplitude / np.max(np.abs(raw[:win]))
        level = scale * 1.0
        y = scale * raw
        # unloading: a raised-cosine ramp from the level back to zero after `hold` seconds
        r = np.clip((tau - hold) / ramp, 0.0, 1.0)
        y = np.where(tau >= hold, level * 0.5 * (1.0 + np.cos(np.pi * r)), y)
        clean[seg] += y
        w = np.concatenate(([0.0], y[:win - 1]))  # from the last sample before the onset
        rows.append({
            "onset_time": float(t0),
            "level": float(level),
            "frequency": float(shape.frequency),
            "impact": float(shape.impact),
            "amplitude_peak": float(amplitude(w, "peak", pre=0.0)),
            "amplitude_overshoot": float(amplitude(w, "overshoot", post=level)),
            "amplitude_half_pp": float(amplitude(w, "half_pp")),
            "peak_time": float(t[i0 - 1 + int(np.argmax(np.abs(w)))]),
            # the shape's own parameters: y = scale * transient(tau; level=1, ...) (for the
            # Cramer-Rao bound in scripts/detection_accuracy.py)
            "scale": float(scale),
            "jump": float(shape.jump),
            "c": float(shape.c),
        })
    truth = pd.DataFrame(rows)

    x = clean.copy()
    x += noise * rng.standard_normal(n)
    if hum:
        x += hum * np.sin(2.0 * np.pi * 50.0 * t + rng.uniform(0, 2 * np.pi))
    if drift:
        x += drift * np.sin(2.0 * np.pi * t / 900.0) + drift * (t / max(duration, 1e-9) - 0.5)
    if clip is not None:
        x = np.clip(x, -clip, clip)

    busy = np.zeros(n, dtype=bool)  # impact windows (and a margin before them)
    for t0 in onsets:
        i0 = int(t0 * rate)
        busy[max(0, i0 - int(0.6 * rate)):i0 + win] = True
    glitch_index = np.sort(rng.choice(np.arange(3, n - 3), size=glitches, replace=False)) \
        if glitches else np.zeros(0, dtype=int)
    if glitches:
        size = np.maximum(rng.uniform(15.0, 60.0, glitches) * noise, rng.uniform(3.0, 10.0,
                                                                                   glitches))
        x[glitch_index] += size * rng.choice([-1.0, 1.0], glitches)
    for _ in range(dropouts):
        length = int(rng.integers(5, 41))
        for _attempt in range(100):
            s = int(rng.integers(0, n - length))
            if dropouts_in_events or not busy[s:s + length].any():
                x[s:s + length] = np.nan
                break

    data = {"torque": x}
    if speeds:
        drive = np.zeros(n)
        driven = np.full(n, DRIVEN_SPEED)
        sync_times = []
        for t0 in onsets:
            ts = t0 - rng.uniform(0.03, 0.08)  # the driving side catches up, then meshes
            sync_times.append(ts)
            spin = np.clip((t - (ts - 2.0)) / 2.0, 0.0, 1.0) * DRIVEN_SPEED
            down = (1.0 - np.clip((t - (t0 + hold)) / ramp, 0.0, 1.0)) * DRIVEN_SPEED
            this = np.where(t < ts, spin, np.where(t < t0 + hold, DRIVEN_SPEED, down))
            active = (t >= ts - 2.0) & (t < t0 + hold + ramp)
            drive = np.where(active, this, drive)
        truth["sync_time"] = sync_times
        data["speed_drive"] = drive + 0.02 * rng.standard_normal(n)
        data["speed_driven"] = driven + 0.02 * rng.standard_normal(n)
    frame = pd.DataFrame(data, index=pd.Index(t, name="time"))
    rec = Recording(frame, {"source": f"synthetic(seed={seed})", "format": "synthetic",
                            "nominal_rate": rate, "measured_rate": rate})
    return Trace(recording=rec, truth=truth, clean=clean,
                 noise_rms=float(math.sqrt(noise ** 2 + hum ** 2 / 2.0)),
                 glitch_index=glitch_index)


def campaign(n_events: int = 6, *, spacing: float = 12.0, amplitudes=(5.0, 60.0), seed: int = 0,
             **options) -> Trace:
    """``n_events`` random engagements ``spacing`` seconds apart (first at ``spacing / 2``)."""
    rng = np.random.default_rng(seed + 1_000_003)
    shapes = random_shapes(n_events, rng, amplitudes)
    onsets = spacing / 2 + spacing * np.arange(n_events) + rng.uniform(0, 0.5, n_events)
    onsets = np.round(onsets, 4)
    return engagement_trace(onsets, shapes, duration=spacing * n_events, seed=seed, **options)


def crb_peak(row, sigma: float, rate: float = 1000.0, pre: float = 0.5,
             window: float = 0.5) -> float:
    """Cramer-Rao lower bound (standard deviation, N·m) of the ``peak`` amplitude of one
    engagement of :func:`engagement_trace` (``row``: its truth row), for any unbiased estimator
    using the samples from ``pre`` seconds before the onset to ``window`` seconds after it, in
    white Gaussian noise of ``sigma`` N·m.

    The model is the generator's own (:func:`transient`, scaled):
    ``x = p0 + H(tau) [L + exp(-s tau) (A cos(w tau) + B sin(w tau))]``, ``tau = t - t0``, with
    theta = (p0, L, A, B, s, w) unknown. The onset t0 is not among them: between two samples a
    shift of t0 moves no sample of the step and only delays the damped sinusoid, which is
    exactly a change of A and B (``e^{s d} (A cos(w (tau - d)) ...)``), so on the samples t0 is
    not identifiable beyond which sample comes first, the Fisher matrix with it is singular, and
    the bound of anything computed from the samples (the peak is) is the same with t0 held.
    Fisher information ``F = J^T J / sigma^2`` from the Jacobian of the noise-free samples; the
    peak functional ``P = max_i |x_i - p0|`` by the delta method, its gradient that of the
    sample setting the maximum: ``var P >= g^T F^-1 g``. Hum and drift, where the record has them, are treated as
    known, so the bound is (slightly) optimistic for such records, never pessimistic.
    """
    dt = 1.0 / rate
    t0 = float(row.onset_time)
    s = math.log(10.0) / float(row.impact)
    w = 2.0 * math.pi * float(row.frequency)
    a = -(1.0 - float(row.jump))
    L = float(row.scale)
    A = L * a
    B = L * (s * a / w + float(row.c))
    i = np.arange(math.ceil((t0 - pre) * rate - 1e-9), math.ceil((t0 + window) * rate - 1e-9))
    tau = i * dt - t0
    H = (tau >= 0.0).astype(np.float64)
    tp = np.maximum(tau, 0.0)
    e = np.exp(-s * tp)
    cs, sn = np.cos(w * tp), np.sin(w * tp)
    osc = e * (A * cs + B * sn)
    f = H * (L + osc)
    J = np.column_stack([
        np.ones_like(tau),                                           # p0
        H,                                                           # L
        H * e * cs,                                                  # A
        H * e * sn,                                                  # B
        -tp * H * osc,                                               # s
        H * tp * e * (B * cs - A * sn),                              # w
    ])
    k = int(np.argmax(np.abs(f)))
    g = np.sign(f[k]) * J[k]
    g[0] = 0.0  # the peak is measured from p0
    # g^T (J^T J)^-1 g = |R^-T g|^2 with J = QR, the columns scaled to unit norm first (their
    # sizes differ by orders of magnitude)
    norm = np.linalg.norm(J, axis=0)
    R = np.linalg.qr(J / norm, mode="r")
    z = np.linalg.solve(R.T, g / norm)
    return float(sigma * np.linalg.norm(z))


def _window_samples(row, rate, pre, window):
    """Sample times (s) from ``pre`` s before the onset to ``window`` s after it."""
    t0 = float(row.onset_time)
    i = np.arange(math.ceil((t0 - pre) * rate - 1e-9), math.ceil((t0 + window) * rate - 1e-9))
    return i / rate


def _shape_parameters(row):
    """(L, A, B, s, w) of :func:`transient` for a truth row, in N·m, 1/s and rad/s."""
    s = math.log(10.0) / float(row.impact)
    w = 2.0 * math.pi * float(row.frequency)
    L = float(row.scale)
    a = -(1.0 - float(row.jump))
    return L, L * a, L * (s * a / w + float(row.c)), s, w


def crb_onset(row, sigma: float, rate: float = 1000.0, pre: float = 0.5,
              window: float = 0.5) -> float:
    """Cramer-Rao lower bound (standard deviation, s) of the onset ``t0`` of one engagement of
    :func:`engagement_trace`, given the size of its jump, from the samples ``pre`` s before to
    ``window`` s after it in white Gaussian noise of ``sigma`` N·m.

    The model is :func:`crb_peak`'s, ``x = p0 + H(tau) [L + exp(-s tau) (A cos(w tau) +
    B sin(w tau))]``, with the jump ``J = L + A`` (the value just after the onset) held at its
    true value, and theta = (p0, L, B, s, w, t0) unknown. With ``J = 0`` (a start from rest) the
    model is continuous in ``t0`` and this is THE bound of the onset. With a jump, ``t0``
    enters the samples smoothly only through the transient after it (the shift within a
    sample of the jump itself changes no sample: see ``crb_peak``), and the Fisher information
    here is that of the smooth start alone (initial slope ``-s A + w B``, curvature): a jump
    well above the noise pins the onset to its sample interval, better than this says, so
    for such events the number is not a bound; :func:`onset_miss_bound` is, for any jump.
    Derivative in t0: ``-dy/dtau`` after the onset (almost everywhere).
    """
    L, A, B, s, w = _shape_parameters(row)
    t = _window_samples(row, rate, pre, window)
    tau = t - float(row.onset_time)
    H = (tau >= 0.0).astype(np.float64)
    tp = np.maximum(tau, 0.0)
    e = np.exp(-s * tp)
    cs, sn = np.cos(w * tp), np.sin(w * tp)
    osc = e * (A * cs + B * sn)
    dosc = e * (B * cs - A * sn)  # d osc / d (w tau), per unit w tau
    J = np.column_stack([
        np.ones_like(tau),               # p0
        H * (1.0 - e * cs),              # L (A = J - L moves with it)
        H * e * sn,                      # B
        -tp * H * osc,                   # s
        H * tp * dosc,                   # w
        -H * (-s * osc + w * dosc),      # t0: -dy/dtau
    ])
    norm = np.linalg.norm(J, axis=0)
    R = np.linalg.qr(J / norm, mode="r")
    e_t = np.zeros(J.shape[1])
    e_t[-1] = 1.0 / norm[-1]
    z = np.linalg.solve(R.T, e_t)
    return float(sigma * np.linalg.norm(z))


def _constrained_lsq(X, x, R):
    """min ||x - X c|| subject to ``R c >= 0`` (two rows), by the four active sets (convex:
    the feasible active-set solution of least residual is the optimum). Returns the residual.
    Normal equations: X has a few well-scaled columns."""
    G = X.T @ X
    b = X.T @ x
    best, best_rss = None, np.inf
    for active in ((), (0,), (1,), (0, 1)):
        if active:
            # null space of the active rows (QR of their transpose: the trailing columns)
            Q = np.linalg.qr(R[list(active)].T, mode="complete")[0]
            M = Q[:, len(active):]
        else:
            M = np.eye(X.shape[1])
        c = M @ np.linalg.solve(M.T @ G @ M, M.T @ b)
        free = [k for k in (0, 1) if k not in active]
        if free and np.any(R[free] @ c < -1e-9 * (1.0 + np.abs(R[free] @ c))):
            continue
        rss = float(x @ x - 2.0 * c @ b + c @ G @ c)
        if rss < best_rss:
            best, best_rss = c, rss
    return x - X @ best


def onset_miss_bound(row, sigma: float, shift: float = 0.010, rate: float = 1000.0,
                     pre: float = 0.5, window: float = 0.5, constrained: bool = True) -> float:
    """A lower bound on the probability of missing the onset by more than ``shift / 2``
    (5 ms for the default 10 ms), for any estimator, from the binary test between this
    engagement and its nearest look-alike with the onset ``shift`` s earlier or later.

    Two-point (Le Cam) bound: if an estimator were within ``shift / 2`` of the true onset
    under both hypotheses -- H0, this engagement (:func:`crb_peak`'s model at its true
    parameters), and H1, an engagement of the same model class with the onset moved by
    ``shift`` and every other parameter chosen to look as much like H0 as possible -- then
    "which one is nearer" would be a test between them; the least error probability of any
    test between two Gaussian means ``D`` apart (equal priors) is ``Q(D / (2 sigma))``. So for
    any estimator, the average over H0 and H1 of P(|error| > shift / 2) is at least
    ``Q(D / (2 sigma))``, ``D`` the least distance from the true samples to the model class
    with the shifted onset: the pre level, the level ``L``, ``A``, ``B`` by (constrained)
    linear least squares, the decay rate and frequency by scipy's least_squares from the true
    ones (a local minimum only makes ``D`` larger and the bound lower, never invalid; four
    more starts, log rate +-0.3 and log frequency +-0.1, changed nothing on 80 events at
    20 dB). ``constrained``: H1 keeps to the start constraints the detector
    uses (jump and initial slope not against the step; :func:`ingest.transient_onset.onset_rss`);
    without them, to the free start. One mode only (a richer H1 could only come closer: the
    bound is conservative). White noise of ``sigma``; the larger of the earlier and the later
    look-alike's bound is returned. Unlike a Cramer-Rao bound it needs neither unbiasedness
    nor a model smooth in the onset, so it holds for a jump too.
    """
    from scipy.optimize import least_squares
    from scipy.stats import norm as gauss

    L, A, B, s0, w0 = _shape_parameters(row)
    t = _window_samples(row, rate, pre, window)
    t0 = float(row.onset_time)
    tau0 = t - t0
    H0 = tau0 >= 0.0
    tp0 = np.maximum(tau0, 0.0)
    x = H0 * (L + np.exp(-s0 * tp0) * (A * np.cos(w0 * tp0) + B * np.sin(w0 * tp0)))
    direction = 1.0 if L >= 0 else -1.0
    worst = 0.0
    for d in (-shift, shift):
        tau = t - (t0 + d)
        H = (tau >= 0.0).astype(np.float64)
        tp = np.maximum(tau, 0.0)

        def resid(q):
            s, w = np.exp(q)
            e = H * np.exp(-s * tp)
            X = np.column_stack([np.ones_like(tp), H, e * np.cos(w * tp), e * np.sin(w * tp)])
            if not constrained:
                return x - X @ np.linalg.lstsq(X, x, rcond=None)[0]
            # direction * (jump L + A, initial slope -s A + w B) >= 0
            R = direction * np.array([[0.0, 1.0, 1.0, 0.0], [0.0, 0.0, -s, w]])
            return _constrained_lsq(X, x, R)

        q0 = np.log([s0, w0])
        sol = least_squares(resid, q0)
        dist = min(float(np.linalg.norm(resid(q0))), float(np.linalg.norm(sol.fun)))
        worst = max(worst, float(gauss.sf(dist / (2.0 * sigma))))
    return worst
