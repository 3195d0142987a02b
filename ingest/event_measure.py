"""The measurement of one detected engagement (:func:`measure_event`): its pre-event level and
noise (a significant straight line over the pre stretch followed, :func:`pre_trend`), the flags
of its window (clipped, dropout, overlap, truncated, glitch removed, unsteady pre level: one
that bends, swings, or changes its slope at the event, :func:`_slope_changes`), the
noise-free estimate of the event (the least-squares fit of :mod:`ingest.transient_fit` below
``fit_below_snr``, else the despiked window low-passed at 100 Hz or more, or the fit where that
filter would move its curve's extremes; ``fit_poor`` where the estimate does not follow the
window), and on it the onset, the amplitudes by every definition of :mod:`ingest.amplitude`,
the peak, the duration and the speed synchronisation (:mod:`ingest.speed_sync`). The detection
that finds the candidates is :mod:`ingest.events`.
"""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np
from scipy import signal

from ingest.amplitude import DEFINITIONS, amplitude, peak_index
from ingest.speed_sync import sync_time
from ingest.transient_basis import model as fit_model
from ingest.transient_fit import fit_transient, second_step, spectral_lines
from ingest.transient_onset import constrained_onset
from ingest.trigger import MAD_TO_SIGMA

COLUMN_UNITS = {
    "event": "", "onset_time": "s", "sync_time": "s", "peak_time": "s", "end_time": "s",
    "pre_level": "N·m", "post_level": "N·m", "amplitude": "N·m", "amplitude_peak": "N·m",
    "amplitude_overshoot": "N·m", "amplitude_half_pp": "N·m", "duration": "s", "noise": "N·m",
    "snr_db": "dB", "frequency": "Hz", "fit_rms": "N·m", "estimator": "", "clipped": "",
    "dropout": "", "overlap": "", "truncated": "", "glitch_removed": "", "fit_poor": "",
    "no_sync": "", "merged_suspect": "", "unloading": "", "unsteady_pre": "", "quality": "",
}
COLUMNS = list(COLUMN_UNITS)
FLAGS = ("clipped", "dropout", "overlap", "truncated", "glitch_removed", "fit_poor", "no_sync",
         "merged_suspect", "unloading", "unsteady_pre")
#: unsteady_pre: the pre-event level bends away from a straight line (or moves faster than one
#: can follow), or the record after the window runs along another line (a load ramp that starts
#: or ends with the engagement), by more than this fraction of the peak amplitude within the
#: event window: the amplitude is uncertain by about as much (the issue's amplitude
#: tolerance, 2 %)
UNSTEADY_FRACTION = 0.02
#: a trend coefficient of the pre stretch counts where it is beyond this many standard errors
#: (noise alone: ~6e-7 of events; the synthetic sweep's 0.5 N·m drift stays under 0.3)
TREND_SIGNIFICANCE = 5.0


#: the fit's search band for modes (Hz; a quarter of the rate at most): Fig. 12's are 10-50 Hz
FIT_BAND = 200.0
#: where a fit in that band does not reach the noise, modes are searched up to this fraction
#: of the rate: a decaying mode is identifiable from its samples up to near Nyquist (the
#: despiker keeps the crests of one up to 0.46 of the rate, ingest/glitches.py)
WIDE_BAND = 0.49
#: the filtered estimate's cut-off stays below this fraction of the rate (under Nyquist)
FILTER_LIMIT = 0.4
#: above fit_below_snr the fit's curve is used instead where the filter would move its
#: extremes by more than this fraction of its peak (the filtered estimate's noise bias there
#: is under 0.5 %)
FILTER_LOSS = 0.005


def _misses_noise(fit, noise: float, sigma_x: float) -> bool:
    """No fit, or one whose residual RMS is above 1.5 x the noise (the scatter of a MAD over
    ~500 samples is well inside that)."""
    return fit is None or not fit["free"]["rms"] <= 1.5 * max(noise, sigma_x) + 1e-12


@functools.lru_cache(maxsize=16)
def _lowpass_sos(cutoff: float, fs: float) -> np.ndarray:
    """Order-4 Butterworth low-pass, second-order sections (cached: one design per rate)."""
    return signal.butter(4, cutoff, fs=fs, output="sos")


def _line_at_band_edge(fit, t, dt, t_lo, f_max, fs) -> bool:
    """Whether the strongest spectral line of the residual of ``fit`` (None: no fit) over the
    impact (0.3 s from ``t_lo``, as :func:`ingest.transient_fit.fit_transient` searches it),
    up to WIDE_BAND x the rate ``fs``, lies above 0.9 ``f_max``: a mode beyond the fit's
    band, or at its edge (a 200 Hz mode whose refined frequency stepped over the edge was
    dropped)."""
    if fit is None:
        return True
    near = (t >= t_lo) & (t <= t_lo + 0.3)
    if near.sum() < 8:
        return False
    lines = spectral_lines(fit["free"]["resid"][near], dt, WIDE_BAND * fs, count=1)
    return bool(len(lines) and lines[0] > 0.9 * f_max)


def _highest_mode(fit, noise: float) -> float:
    """The highest frequency (Hz) among the modes of a fit that reaches the noise (``fit``,
    None: none), counting the modes of at least a tenth of the strongest's amplitude; 0 where
    there is none."""
    if _misses_noise(fit, noise, noise):
        return 0.0
    free = fit["free"]
    sizes = np.hypot(free["coef"][1::2], free["coef"][2::2])
    if not len(sizes) or not sizes.max() > 0:
        return 0.0
    return float(np.max(free["freqs"][sizes >= 0.1 * sizes.max()]))


def _filtered_cutoff(fit, noise: float) -> float:
    """The filtered estimate's low-pass cut-off (Hz): 100 Hz (Fig. 12's modes are 10-50 Hz;
    the order-4 filter, applied forwards and backwards, keeps 99.2 % of 50 Hz), or 3 x the
    highest frequency among the modes of a fit that reaches the noise (:func:`_highest_mode`)
    where that is more (it keeps 99.97 % there): an engagement ringing at 80 or 120 Hz was cut
    to 92 and 70 %."""
    return max(100.0, 3.0 * _highest_mode(fit, noise))


def _filter_loss(free, ts, dt, fs, noise) -> float:
    """How far the filtered estimate would move the extremes of the fitted curve ``free`` (a
    fit that reaches the noise) at the times ``ts``, as a fraction of its peak: the curve's
    jump taken out, low-passed at the cut-off of :func:`_filtered_cutoff` (at most
    FILTER_LIMIT x the rate), the jump put back, the pre level before the onset, as the
    filtered path does with the window."""
    curve = fit_model(ts, free, dt)
    peak = float(np.max(np.abs(curve))) if len(curve) else 0.0
    if not peak > 0:
        return 0.0
    cutoff = min(_filtered_cutoff({"free": free}, noise), FILTER_LIMIT * fs)
    jump = np.where(ts >= free["t0"], curve[min(len(curve) - 1,
                                                int(np.searchsorted(ts, free["t0"])))], 0.0)
    low = signal.sosfiltfilt(_lowpass_sos(cutoff, fs), curve - jump) + jump
    low[ts < free["t0"]] = 0.0  # before the onset: the pre level
    return max(abs(float(curve.max() - low.max())), abs(float(low.min() - curve.min()))) / peak


def line_slope(t, y, sigma):
    """The least-squares line through the samples ``y`` at the times ``t`` (s): ``(slope,
    standard_error, coefficients)``, the slope in N·m/s, its standard error from the noise
    ``sigma`` or the residual's robust spread where larger (a bandwidth-limited meter's noise
    is not white), the coefficients (intercept, slope) about the mean time."""
    tc = t - float(np.mean(t))
    line = np.polynomial.polynomial.polyfit(tc, y, 1)
    res = y - np.polynomial.polynomial.polyval(tc, line)
    spread = max(float(sigma), float(MAD_TO_SIGMA * np.median(np.abs(res - np.median(res)))))
    return float(line[1]), spread / math.sqrt(float(np.sum(tc ** 2))), line


def _slope_changes(t, x, x_raw, fin, end_i, nxt, opts, fs, sigma, allowed_rate) -> bool:
    """Whether the post stretch (the samples ``x`` after the window's end ``end_i``, as long as
    the pre stretch, ``opts["pre_window"]``, and before the next candidate's onset search,
    ``nxt`` less 30 ms; at least 50 finite samples of ``x_raw``) runs along a line whose slope
    differs from the pre stretch's (its finite samples ``fin``) beyond
    :data:`TREND_SIGNIFICANCE` standard errors of the difference and by more than
    ``allowed_rate`` (N·m/s: the rate at which the level leaves the line by the allowed
    fraction of the peak over the window). After the window an engagement of Fig. 12's range
    has settled (0.5 s after the onset: under 0.3 % of its envelope for a 0.2 s impact)."""
    hi = min(len(x), end_i + int(round(opts["pre_window"] * fs)),
             nxt - int(round(0.03 * fs)))
    after = np.flatnonzero(np.isfinite(x_raw[end_i:max(end_i, hi)])) + end_i
    if len(after) < 50:
        return False
    block = max(1, int(round(0.01 * fs)))

    def rate(idx):
        # through means over 10 ms: noise of any colour is decorrelated there (a band-limited
        # meter's neighbouring samples are not, and their line's standard error was too small:
        # 2 of 48 ordinary engagements in 100 Hz noise at 20 dB were flagged)
        m = len(idx) // block
        if m < 5:
            return line_slope(t[idx], x[idx], sigma)[:2]
        use = idx[:m * block].reshape(m, block)
        return line_slope(t[use].mean(axis=1), x[use].mean(axis=1),
                          sigma / math.sqrt(block))[:2]

    post_rate, post_se = rate(after)
    pre_rate, pre_se = rate(fin) if len(fin) >= 50 else (0.0, 0.0)
    change = post_rate - pre_rate
    return bool(abs(change) > TREND_SIGNIFICANCE * math.hypot(post_se, pre_se)
                and abs(change) > allowed_rate)


def pre_trend(t_pre, y_pre, sigma):
    """The pre-event stretch's trend: ``(slope, bend, sigma_q, sigma_fast)`` of the samples
    ``y_pre`` at the
    times ``t_pre`` (s). ``slope`` (N·m/s) the least-squares line's, 0 where it is within
    :data:`TREND_SIGNIFICANCE` standard errors (the noise: ``sigma``, or the residual's robust
    spread where larger; a bandwidth-limited meter's noise is not white); ``bend(t)`` the
    least-squares parabola's departure from that line at the times ``t`` (zero where its
    curvature is not significant); ``sigma_q`` the robust spread of the residual about the
    parabola; ``sigma_fast`` that residual's robust spread of differences over 10 ms, over
    sqrt(2): the noise whatever its colour (a band-limited meter's noise, whose neighbouring
    differences are under half its spread, is decorrelated within 10 ms), little of a swing
    of a few Hz. A steady stretch (no significant slope: every record of the synthetic sweep
    and of the bundled campaigns) keeps its median as the level."""
    t_mid = float(np.mean(t_pre))
    tc = t_pre - t_mid
    slope, slope_se, line = line_slope(t_pre, y_pre, sigma)
    if not abs(slope) > TREND_SIGNIFICANCE * slope_se:
        slope = 0.0
    quad = np.polynomial.polynomial.polyfit(tc, y_pre, 2)
    res2 = y_pre - np.polynomial.polynomial.polyval(tc, quad)
    sigma_q = float(MAD_TO_SIGMA * np.median(np.abs(res2 - np.median(res2))))
    lag = max(1, int(round(0.01 / float(np.median(np.diff(t_pre))))))
    fast = res2[lag:] - res2[:-lag]
    sigma_fast = (float(MAD_TO_SIGMA * np.median(np.abs(fast - np.median(fast)))) / math.sqrt(2.0)
                  if len(fast) else 0.0)
    s2 = max(float(sigma), sigma_q)
    # the curvature's standard error: the x^2 column orthogonal to the line's
    design = np.vander(tc, 3, increasing=True)
    cov = np.linalg.pinv(design.T @ design)
    curved = abs(float(quad[2])) > TREND_SIGNIFICANCE * s2 * math.sqrt(float(cov[2, 2]))

    def bend(t):
        if not curved:
            return np.zeros(np.shape(t))
        u = np.asarray(t, dtype=np.float64) - t_mid
        return (np.polynomial.polynomial.polyval(u, quad)
                - np.polynomial.polynomial.polyval(u, line))

    return slope, bend, sigma_q, sigma_fast


def measure_event(k, start, first_on, starts, t, x, x_raw, glitches, recording, opts,
             definition, dt, sigma_x, x_unfiltered, speeds=False, noise_floor=0.0,
             gap_limit=None, hum=None):
    """Measure candidate ``k`` of a record: one row of :func:`ingest.detect_events`' table
    (the columns of :data:`COLUMN_UNITS`, the flags of :data:`FLAGS`).

    ``start`` and ``first_on`` are the sample where its statistic left the "off" level and
    where it reached "on"; ``starts`` those of every candidate (the next one bounds this one's
    window). ``t`` the time (s); ``x`` the torque despiked and, if asked, low-passed, dropouts
    bridged; ``x_unfiltered`` the same before the low-pass; ``x_raw`` as recorded (NaN kept:
    the flags and the samples used); ``glitches`` the despiked samples. ``opts`` the options
    (:data:`ingest.events.DEFAULTS`), ``definition`` the amplitude definition of the
    ``amplitude`` column, ``dt`` the sample step (s), ``sigma_x`` the record's white-noise
    sigma (N·m), ``speeds`` as :func:`ingest.speed_sync.sync_time` takes them,
    ``noise_floor`` (N·m) the least noise the reading can show (its quantisation noise,
    :func:`ingest.trigger.resolution` / sqrt(12); 0 for a continuous reading), ``gap_limit``
    (s) the step beyond which the window has a dropout (default 1.5 ``dt``;
    :func:`ingest.data_checks.gap_step` on a jittery clock), ``hum`` the record's mains hum
    (N·m per sample, :func:`ingest.hum.hum_estimate`; None: none found), already taken
    out of ``x`` and ``x_unfiltered`` and taken out of ``x_raw``'s pre-event stretch here (the
    flags look at the raw samples). Loops over events, not samples.
    """
    n = len(x)
    fs = 1.0 / dt
    win = int(round(opts["window"] * fs))
    nxt = int(starts[k + 1]) if k + 1 < len(starts) else n
    overlap = bool(k + 1 < len(starts) and nxt - start < win)
    truncated = bool(k + 1 == len(starts) and n - start < win)  # the record ends in the window
    # onset search range: from a little before the statistic left "off" to its "on" crossing
    lo_i = max(0, start - int(round(0.03 * fs)))
    # (the centred moving mean crosses up to m/2 samples early at a jump: search past it)
    hi_i = min(n - 1, max(lo_i + 1, first_on + max(1, int(round(opts["smooth"] * fs))) + 1))
    # pre-event stretch: before the search range; when the record starts inside the search's
    # 30 ms lead, what there is before the statistic left "off" (less the centred moving
    # mean's half-width, by which it leaves early at a jump)
    pre_hi = lo_i
    if start - int(round(0.03 * fs)) < 0:
        pre_hi = max(0, start - max(1, int(round(opts["smooth"] * fs))) // 2 - 1)
    pre_lo = max(0, pre_hi - int(round(opts["pre_window"] * fs)))
    prev_end = int(starts[k - 1]) + win if k > 0 else 0
    pre_lo = max(pre_lo, min(prev_end, pre_hi - 10))
    # the record starts less than 50 ms before the event: too little of it before for the
    # pre level and the noise (or none: the record starts inside the event)
    truncated |= bool(pre_lo == 0 and pre_hi < int(round(0.05 * fs)))
    pre_seg = x_raw[pre_lo:pre_hi]
    if hum is not None:  # the level and the noise without the mains hum
        pre_seg = pre_seg - hum[pre_lo:pre_hi]
    pre_seg = pre_seg[np.isfinite(pre_seg)]
    few = len(pre_seg) < 10  # too few for a MAD: the record's white-noise sigma instead
    if len(pre_seg) < 5:
        pre_seg = x[max(0, pre_hi - 5):pre_hi + 1]
    pre = float(np.median(pre_seg))
    # (a quantised reading quieter than its step has a MAD of 0, not no noise)
    noise = float(sigma_x) if few else float(MAD_TO_SIGMA * np.median(np.abs(pre_seg - pre)))
    # a level that moves over the pre stretch (a load ramp, a slow swing of the rig): its
    # median is not the level at the onset, nor its spread the noise (a 0.5 Hz, 10 N·m swing
    # under a 20 N·m engagement measured 10-34 N·m, unflagged). A significant straight line is
    # followed: the window is measured with the line taken out, the levels as at the onset
    slope, bend, sigma_q, sigma_fast = 0.0, None, 0.0, 0.0
    t_ref = float(t[lo_i])  # the line's reference: the onset search's start
    fin = np.flatnonzero(np.isfinite(x_raw[pre_lo:pre_hi])) + pre_lo
    if len(fin) >= 50:
        slope, bend, sigma_q, sigma_fast = pre_trend(t[fin], x[fin],
                                                     max(float(sigma_x), float(noise_floor)))
        if slope:
            level_line = x[fin] - slope * (t[fin] - t_ref)
            pre = float(np.median(level_line))
            noise = float(MAD_TO_SIGMA * np.median(np.abs(level_line - pre)))
    noise = max(noise, float(noise_floor))
    end_i = min(n, lo_i + win + (hi_i - lo_i), nxt)

    seg = slice(lo_i, end_i)
    # the window, and the onset search's samples before any low-pass: with the pre-event line
    # taken out, where there is one
    x_seg, x_search = x[seg], x_unfiltered[lo_i:hi_i + 3]
    if slope:
        x_seg = x_seg - slope * (t[seg] - t_ref)
        x_search = x_search - slope * (t[lo_i:lo_i + len(x_search)] - t_ref)
    ts, ys, ok = t[seg], x_seg - pre, np.isfinite(x_raw[seg])
    raw = x_raw[seg]
    clipped = bool(np.isinf(raw).any())  # a DAQ's out-of-range: past the sensor's range
    rng = opts["sensor_range"]
    finite_raw = raw[np.isfinite(raw)]
    if rng is not None and len(finite_raw):
        at = np.abs(raw) >= float(rng) * (1 - 1e-9)
        clipped = bool(at.any())
        ok &= ~at
    # three equal samples at the window's extreme: a flat top at the sensor's range, where the
    # noise makes equal samples improbable, i.e. at least 3 resolution steps of noise. A
    # noise-free reading (a model trace, a clean step, whose settled level is its extreme) and
    # a quantised one quieter than that repeat samples without clipping (the flat level was
    # removed as clipped: a clean 10 N·m step measured 0 N·m, flagged clipped)
    flat_means_clipped = sigma_x > 0 and sigma_x >= 3.0 * math.sqrt(12.0) * float(noise_floor)
    if len(finite_raw) >= 3 and flat_means_clipped:
        for extreme in (np.nanmax(raw), np.nanmin(raw)):
            flat = raw == extreme
            if np.convolve(flat, np.ones(3), "valid").max() >= 3:
                clipped = True
                ok &= ~flat
    gaps = np.diff(ts) > (1.5 * dt if gap_limit is None else gap_limit)
    dropout = bool((~np.isfinite(raw)).any() or gaps.any())
    glitch_removed = bool(np.any((glitches >= lo_i) & (glitches < end_i)))

    fit = None
    # residual at the noise (within the scatter of a MAD over ~500 samples): the model is enough
    target = 1.25 * max(noise, sigma_x, 1e-12)
    f_max = min(fs / 4.0, FIT_BAND)
    use_fit = opts["estimator"] == "fit"  # the amplitudes from the fit
    level = max(noise, sigma_x, 1e-12)
    raw_peak = float(np.max(np.abs(ys[ok]))) if ok.any() else 0.0
    if opts["estimator"] == "auto" and ok.sum() > 20:
        use_fit = 20.0 * math.log10(max(raw_peak, 1e-300) / level) < opts["fit_below_snr"]
        # samples missing in the window (NaN or a gap in the time axis): the fit's curve spans
        # them, the filtered window only draws a straight line across (and loses a peak there)
        use_fit = use_fit or dropout
    # "auto" fits every event: above fit_below_snr only for the merged-pair check below
    if opts["estimator"] != "filtered" and ok.sum() > 20:
        modes = 3 if opts["modes"] == "auto" else int(opts["modes"])
        t0_range = (float(t[lo_i]), float(t[min(hi_i, n - 1)]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            # fit over the impact and its settling: 0.4 s after the onset range (assumed:
            # 2.7 x the ~0.15 s impact of Fig. 12) or the window, whichever is shorter
            span = (ts <= t0_range[1] + min(0.4, opts["window"])) & ok
            fit = fit_transient(ts[span], ys[span], t0_range=t0_range, dt=dt, modes=modes,
                                f_max=f_max, target=target, onset=use_fit,
                                onset_tolerance=float(opts["onset_tolerance"]))
            if (_misses_noise(fit, noise, sigma_x) and WIDE_BAND * fs > f_max
                    and _line_at_band_edge(fit, ts[span], dt, t0_range[0], f_max, fs)):
                # modes above the first band (a stiff bench): searched up to near Nyquist,
                # taken only where they bring the residual to the noise (a fit that reached it
                # in the first band, every 10-50 Hz engagement, is not searched again; nor one
                # whose misfit is below the band's edge: the bundled campaigns' sharp impacts)
                wide = fit_transient(ts[span], ys[span], t0_range=t0_range, dt=dt,
                                     modes=modes, f_max=WIDE_BAND * fs, target=target,
                                     onset=use_fit,
                                     onset_tolerance=float(opts["onset_tolerance"]))
                if not _misses_noise(wide, noise, sigma_x):
                    fit = wide
            if (not use_fit and opts["estimator"] == "auto" and fs > 250
                    and not _misses_noise(fit, noise, sigma_x)
                    and _filter_loss(fit["free"], ts, dt, fs, level) > FILTER_LOSS):
                # the fit reaches the noise with a curve the filter cannot pass (a mode above
                # its cut-off, which stays below Nyquist: a 250 Hz mode at 1 kHz; or one the
                # cut-off rule did not count): the fit's curve, which follows it
                use_fit = True
                t0_c, active = constrained_onset(ts[span], ys[span], dt, *t0_range,
                                                 fit["free"],
                                                 float(opts["onset_tolerance"]))
                fit = dict(fit["free"], t0=t0_c, start=active, free=fit["free"])
    # two engagements closer than the statistic resolves (onsets < ~0.3 s apart) come out as
    # one candidate: the second steps the level again, which the one-onset fit cannot follow.
    # Flagged when the residual's best two-mean split (from 20 ms after the onset) lowers its
    # RSS by more than 50 noise variances (noise alone: ~15 at the maximum over 400 splits)
    # and by more than 1.5 % of the raw peak squared (single transients, even ones the model
    # fits poorly, stay below 1 %; pairs of similar size 0.1-0.2 s apart reach 3-5 %)
    merged = False
    if fit is not None:
        fr = fit["free"]
        _, drop = second_step(ts[span], fr, fr["t0"] + 0.02, ts[span][-1] - 0.03)
        merged = bool(drop > 50.0 * level ** 2 and drop > opts["merged_fraction"] * raw_peak ** 2)
    tried = fit  # kept for the filtered path's cut-off
    if not use_fit:
        fit = None
    fit_poor = _misses_noise(fit, noise, sigma_x)
    if not fit_poor:
        # the onset under the start constraints of an engagement (jump and initial slope not
        # against the step; with a jump or from rest by the BIC: transient_onset.constrained_onset),
        # the curve from the free start, which contains both (choosing the curve per event
        # biased the amplitude: docs/detection-accuracy.md)
        t0 = fit["t0"]
        free = fit["free"]
        model = fit_model(ts, free, dt) + pre
        post = pre + float(free["coef"][0])
        if float(t[n - 1]) - t0 < opts["post_window"]:
            # as on the filtered path: a record that ends sooner after the onset shows no
            # settled level, and the fit's step is then an extrapolation (80 N·m for a 12.4
            # N·m level 8 ms before the end)
            post = float("nan")
        frequency = float(free["freqs"][np.argmax(np.hypot(free["coef"][1::2],
                                                           free["coef"][2::2]))])
        fit_rms = free["rms"]
    else:
        # fallback: the despiked trace, low-passed (zero phase) at 100 Hz (or 3 x the tried
        # fit's modes, _filtered_cutoff) when fs allows.
        # onset: on the despiked trace before any low-pass (a zero-phase filter's pre-ringing
        # moves a jump's first departure earlier by ~1/cut-off): the first sample of three in a
        # row beyond 4 noise sigmas, less half a sample (the departure lies between samples)
        dep = np.abs(x_search - pre) > 4.0 * max(noise, sigma_x, 1e-12)
        run3 = dep[:-2] & dep[1:-1] & dep[2:] if len(dep) >= 3 else dep
        i_on = lo_i + (int(np.argmax(run3)) if run3.any() else hi_i - lo_i)
        t0 = float(t[i_on]) - (0.5 * dt if i_on > lo_i else 0.0)
        y = np.where(ok, x_seg, np.nan)
        good = np.flatnonzero(ok)
        fill = np.interp(np.arange(len(y)), good, y[good]) if len(good) else y
        # filtered without the jump at the onset: a jump, filtered, rings (Gibbs) and its ~7 %
        # overshoot was the peak of a step-like engagement (a clean 10 N·m step measured
        # 10.68 N·m). The step from the pre level to the first sample of the event is taken
        # out before the filter and put back after (on a smooth start it is a few noise
        # sigmas, whose ringing is gone before the peak)
        if fs > 250:
            k_on = i_on - lo_i
            jump = np.zeros(len(fill))
            if np.isfinite(fill[k_on]):
                jump[k_on:] = fill[k_on] - pre
            cutoff = min(_filtered_cutoff(tried, max(noise, sigma_x)), FILTER_LIMIT * fs)
            fill = signal.sosfiltfilt(_lowpass_sos(cutoff, fs), fill - jump) + jump
        model = np.where(ok, fill, np.nan)
        # before the onset the event has not started: the pre level
        model = np.where(ts < t0, pre, model)
        # the post level: the window's last post_window s, after the onset. A record that ends
        # sooner after the onset shows no settled level (its median took the pre-event
        # samples: the post level of an engagement 30 ms before the end was its pre level)
        n_post = max(3, int(opts["post_window"] * fs))
        tail = model[ts >= t0][-n_post:]
        post = (float(np.nanmedian(tail)) if len(tail) >= n_post and np.isfinite(tail).any()
                else float("nan"))
        frequency = float("nan")
        fit_rms = float(fit["rms"]) if fit is not None else float("nan")
    # the window starts at the last sample before the onset (at the pre-event level), so that
    # half_pp and overshoot always include the pre level whatever the sub-sample onset
    # (and before the free-start curve's own step, when that comes first)
    t_curve = min(t0, fit["free"]["t0"]) if not fit_poor else t0
    i0 = max(lo_i, int(np.searchsorted(t, t_curve)) - 1)
    a = i0 - lo_i
    w = model[a:min(len(model), a + win)]
    tw = t[i0:i0 + len(w)]  # the times of w
    if not fit_poor and gaps.any():
        # a gap in the time axis (samples missing, not NaN): the fitted curve is evaluated on
        # the regular grid over it, as it is over NaN samples (the curve was only evaluated at
        # the samples there were: a gap over the peak lost it, 16.6 of 20 N·m)
        t_end = min(float(tw[-1]), float(t[i0]) + opts["window"])
        tw = float(t[i0]) + dt * np.arange(int(math.floor((t_end - t[i0]) / dt + 1e-9)) + 1)
        w = fit_model(tw, fit["free"], dt) + pre
    amps = {d: float(amplitude(w, d, pre=pre, post=post)) for d in DEFINITIONS}
    filtered_poor = False
    if fit_poor:
        # the filtered window against the window it was taken from, at its extremes: a crest
        # the filter took out (a mode above its cut-off: an engagement ringing at 250 Hz read
        # 12 of 20 N·m, unflagged), or one it made, leaves the window's extreme away from the
        # estimate's by more than the noise does (5 sigma: the largest of the few samples at
        # a crest, less the filtered noise there) and by more than 1 % of the peak (half the
        # issue's 2 % tolerance; the filter's own loss on a 10-50 Hz engagement is under
        # 0.1 % at 80 dB). Not the residual's RMS: a spline impact's sharp start, which the
        # peak does not need, leaves 1-3 x the noise of it on the bundled campaigns, whose
        # peaks are within 0.2 % (their extremes: within 2.3 sigma). Beyond the estimate: the
        # window's second largest (smallest) sample, as a crest cut off a mode is cut off its
        # neighbours too, where a bad sample the despiker let through is one (a 0.6 N·m one on
        # the peak of a 20 N·m engagement at 50 dB, the estimate within 0.6 %, was flagged)
        seen = np.sort(x_seg[a:a + len(w)][ok[a:a + len(w)]])
        if len(seen) >= 2 and np.isfinite(w).any():
            w_hi, w_lo = float(np.nanmax(w)), float(np.nanmin(w))
            short = max(float(seen[-2]) - w_hi, w_lo - float(seen[1]),  # cut off
                        w_hi - float(seen[-1]), float(seen[0]) - w_lo)  # made
            filtered_poor = short > max(5.0 * level, 0.01 * amps["peak"])
    ip = int(peak_index(w, definition, pre=pre, post=post))
    thr = opts["settle_fraction"] * amps[definition]
    above = np.flatnonzero(np.abs(w - post) >= thr)
    # duration: from the onset to the first sample after which |x - post| stays below the
    # fraction (the sample after the last one at or above it)
    duration = (float(tw[min(len(w) - 1, int(above[-1]) + 1)]) - t0) if len(above) else 0.0
    if not np.isfinite(post) or not np.isfinite(thr) or (len(above) and above[-1] == len(w) - 1):
        # no settled level, or not settled by the window's end (the record's end, the next
        # event's onset, or a trace that never settles): the duration is not seen (it read as
        # the time to the window's end: 29 ms for an engagement 30 ms before the record's end)
        duration = float("nan")
    sync, no_sync = sync_time(recording, t0, float(tw[ip]), opts["sync_search"], speeds)
    # the levels as at the onset, where the pre-event line was taken out of the window
    pre, post = pre + slope * (t0 - t_ref), post + slope * (t0 - t_ref)
    # an engagement takes up load: its level moves away from the unloaded reading, taken as
    # zero. A level that ends nearer zero than where it started (by more than the noise: the
    # levels are medians and fits over hundreds of samples) and nearer zero than to where it
    # started sheds most of a load (a trip, two runs joined with the second unloaded): not an
    # engagement. Either sign of mounting; a meter's unloaded offset against the load of less
    # than half the step, or far beyond it, does not trip it (docs/detection-accuracy.md)
    unloading = bool(np.isfinite(post) and abs(pre) - abs(post) > noise
                     and abs(post) < abs(post - pre))
    # what the line cannot follow: the pre stretch's significant curvature, extrapolated over
    # the window (the parabola's departure from the line there), or a residual about the
    # parabola well above the noise (a swing too fast for it), beyond UNSTEADY_FRACTION of the
    # peak: the level under the event is not known to that. The noise as the white-noise
    # sigma or the residual's own spread over 10 ms, whichever is larger: a band-limited
    # meter's noise (150-200 Hz at 1 kHz) is twice its neighbours' differences, and every
    # ordinary engagement was flagged
    allowed = UNSTEADY_FRACTION * amps["peak"]
    unsteady_pre = bool(bend is not None and (
        float(np.max(np.abs(bend(tw)))) > allowed
        or (sigma_q > 2.0 * max(float(sigma_x), float(noise_floor), sigma_fast)
            and 2.0 * math.sqrt(2.0) * sigma_q > allowed)))
    # a line that changes at the event (a load ramp that starts or ends with the engagement):
    # the record after the window runs along another slope than the pre stretch. The level
    # under the event then leaves the pre stretch's line somewhere in the window, which the
    # pre stretch cannot show and the fit's step and modes cannot tell from the engagement (at
    # 15 N·m/s a 20 N·m engagement read 20.1-22.7 N·m, at 30 N·m/s 25-30, unflagged)
    unsteady_pre |= _slope_changes(t, x, x_raw, fin, end_i, nxt, opts, fs,
                                   max(float(sigma_x), float(noise_floor)),
                                   allowed / max(float(tw[-1]) - t0, dt))
    row = {
        "event": k,
        "onset_time": t0,
        "sync_time": sync,
        "peak_time": float(tw[ip]),
        "end_time": float(tw[-1]),
        "pre_level": pre,
        "post_level": post,
        "amplitude": amps[definition],
        "amplitude_peak": amps["peak"],
        "amplitude_overshoot": amps["overshoot"],
        "amplitude_half_pp": amps["half_pp"],
        "duration": duration,
        "noise": noise,
        "snr_db": 20.0 * math.log10(amps["peak"] / noise) if noise > 0 and amps["peak"] > 0
        else float("inf"),
        "frequency": frequency,
        "fit_rms": float(fit_rms),
        "estimator": "fit" if not fit_poor else "filtered",
        "clipped": clipped,
        "dropout": dropout,
        "overlap": overlap,
        "truncated": truncated,
        "glitch_removed": glitch_removed,
        "fit_poor": bool((fit_poor and use_fit) or filtered_poor),
        "no_sync": no_sync,
        "merged_suspect": merged,
        "unloading": unloading,
        "unsteady_pre": unsteady_pre,
    }
    row["quality"] = ",".join(f for f in FLAGS if row[f])
    return row
