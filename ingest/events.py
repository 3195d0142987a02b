"""Engagement events in a bench recording: detection, and measurement by a stated definition.

One row per engagement (``detect_events``), one table per campaign (``detect_campaign``). The
amplitude of an event is computed by :func:`ingest.amplitude.amplitude`, the function the model's
traces go through too (``docs/amplitude.md``), applied to a noise-free estimate of the event:
below 45 dB SNR the least-squares fit of a step plus damped modes (the free response of a
lightly damped shaft line to the spline impact, Eqs. (16)-(17); :mod:`ingest.transient_fit`),
its free-start variant, and wherever samples are missing in the window (NaN or a gap in the
time axis: the curve spans them); above it, or where the fit does not reach the noise, the
despiked window low-passed at 100 Hz or more (zero phase), unless that filter would move the
fit's extremes by more than 0.5 % (a mode near or above the cut-off: the fit's curve is then
kept). The ``estimator`` column says which; ``fit_poor`` says the estimate does not follow the
window (a fit that misses the noise, or a filtered extreme off the window's;
:mod:`ingest.event_measure`). The raw trace is kept for the flags.

Detection (vectorised numpy over the whole record, the statistics in :mod:`ingest.trigger`;
loops run over candidate events only):

0. dropouts (NaN runs, and +-inf samples: a DAQ's out-of-range, as are instruments'
   overflow codes of magnitude :data:`OVERFLOW_CODE` and more, SCPI's 9.9E37) are bridged,
   for the statistic only, by a straight line between the medians of the samples either side
   (:func:`ingest.trigger.bridge_dropouts`); the measurement skips them and flags the event
   ``dropout``;
1. single-sample glitches are found by a median-of-3 test with curvature and isolation checks,
   bursts of two samples or more (at most ``glitch_width``, 3 ms, and 64 samples) by the same
   tests against the chord of their neighbours (from four samples on, also jumping in and
   out: edge steps over 3 x any inside one), and both bridged by a straight line between the
   samples either side (never peaks, never events; their samples counted and the event flagged);
2. optional zero-phase Butterworth low-pass (``lowpass``, Hz; ``scipy.signal.sosfiltfilt``),
   recorded in ``recording.meta["processing"]``; its cut-off lies between 1e-4 of the sample
   rate (lower, the filter settles over hours and takes the transient with it) and half of it;
2b. mains hum (50 / 60 Hz and harmonics) and other stationary lines (records of 20 s or more)
   are estimated (:func:`ingest.hum.mains_hum`, :func:`ingest.hum.stationary_lines`,
   :func:`ingest.hum.hum_estimate`, the engagements left out; a peak that is mostly gone
   between the engagements, their own ringing, is dropped) and taken out of the
   measurement where they are above half the white noise (``attrs["hum_lines"]``; the flags
   still look at the raw samples), and out of what the statistic sees where above twice
   (``attrs["hum_lines_in_statistic"]``);
3. the statistic is the deviation of a short moving average (``smooth``) from a trailing
   straight-line baseline (``baseline`` seconds, ending ``guard`` seconds earlier, extrapolated):
   slow drift and slow load ramps cancel, a step or an impact does not. ``method="mad"``
   thresholds it in units of its own robust spread (1.4826 MAD); ``method="sta_lta"`` thresholds
   the ratio of its short- to long-term mean square (ObsPy's classic STA/LTA idea, cumsum-based;
   the LTA seeded with the noise level before the record, so it works from the start). Until
   the record holds a full baseline (the first ``baseline + guard`` seconds) the baseline is
   the mean of all of the record ``guard`` seconds back, from 10 samples on;
4. hysteresis: an event starts where the statistic leaves the "off" level and holds while it
   stays above it, and counts only if it reaches the "on" level; quiet spells shorter than
   ``hold`` do not split an event; a candidate must rise to its maximum within ``rise`` seconds
   (a slow ramp is not an engagement);
5. a run in which the envelope of the statistic, after its peak, rises again above
   ``split_factor`` x its lowest value since (and above "on") holds a second engagement that
   started while the first still rang: it is split there (:func:`ingest.trigger.split_runs`);
6. a candidate that the corner of a load ramp explains (the slope changing, sharply or over
   tens of ms, with no step and no ringing) is no engagement and is dropped: with the best
   continuous corner taken out (:func:`ingest.trigger.corner_residual`) the statistic stays
   below half the candidate's peak (``_ramp_corners``; docs/detection-accuracy.md,
   "Load ramps"). The statistic cancels a straight ramp but not its corners, whose deviation
   peaks 73 ms after them, inside the rise gate.

Events closer together than ``window`` are both kept and flagged (``overlap``), and the earlier
one's measurement window stops at the later one's onset. Onsets less than about 0.25-0.3 s
apart (the first one's peak, plus ``split_width``, plus the rise of the second) are not
resolved into two: they come out as one event, flagged ``merged_suspect`` when the one-onset
fit's residual shows a second step (:func:`ingest.transient_fit.second_step`; pairs of
similar size; not with ``estimator="filtered"``, which fits nothing; see
docs/detection-accuracy.md).

A step that sheds load (a trip, or a second run joined to the first with continuous time,
starting unloaded) is detected like any other, and reported flagged ``unloading``.

A pre-event level that moves along a straight line (a slow load ramp) is followed where the
line over the pre stretch is significant against the noise; one that bends or swings under
the event by more than 2 % of its peak (a slow swing of the rig) cannot be told from before
it, and the event is flagged ``unsteady_pre`` (:func:`ingest.event_measure.pre_trend`); so it
is where the record after the window runs along another slope than the pre stretch (a load
ramp starting or ending with the engagement, whose corner under it cannot be told).

Each candidate is measured by :func:`ingest.event_measure.measure_event`. Speed channels, when
present, give the synchronisation time (the driving side catching the driven side,
:func:`ingest.speed_sync.sync_time`) and the ``no_sync`` flag; detection itself uses the torque
only.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import signal

from ingest.amplitude import DEFINITIONS
from ingest.data_checks import gap_step
from ingest.event_measure import COLUMN_UNITS, COLUMNS, FLAGS, measure_event
from ingest.recording import IngestError, Recording
from ingest.speed_sync import speed_channels
from ingest.glitches import find_glitches, patch_glitches
from ingest.hum import hum_estimate, mains_hum, stationary_lines
from ingest.trigger import (bridge_dropouts, corner_residual, detrended_deviation, deviation_gain,
                            hysteresis_runs, resolution, robust_sigma, rounding_sigma, split_runs,
                            sta_lta)

METHODS = ("mad", "sta_lta")
#: N·m: a torque sample at or beyond this magnitude is an instrument's overflow code (SCPI
#: instruments write 9.9E37 for an overflow and 9.91E37 for not-a-number; a float32 log
#: saturates at 3.4E38), out of range like +-inf. No torque meter reads within 1e20 of it.
OVERFLOW_CODE = 1e30

#: Default options. Values are assumed, with the reason given (no paper value exists):
DEFAULTS = {
    "threshold": None,  # "on" level; None -> 8 MAD-sigmas ("mad") or STA/LTA ratio 25 ("sta_lta")
    "off_fraction": 0.5,  # "off" level = off_fraction * threshold (hysteresis)
    "window": 0.5,  # s, measurement window from onset; Fig. 12's impact lasts ~0.15 s
    "settle_fraction": 0.10,  # duration: until |x - post| stays below 10 % of the amplitude
    "pre_window": 0.5,  # s of pre-event stretch for the pre level and the noise
    "post_window": 0.15,  # s at the end of the window for the raw post level
    "smooth": 0.005,  # s, moving average of the statistic (5 samples at 1 kHz; < 1/4 of 50 Hz)
    "baseline": 0.2,  # s, trailing baseline length
    "guard": 0.01,  # s between the baseline and the sample it is compared with
    "hold": 0.1,  # s, quiet spells shorter than this do not end an event (> half a 10 Hz period)
    "rise": 0.15,  # s, an engagement reaches its largest deviation within this after it starts
    "sta": 0.02,  # s, STA window
    "lta": 2.0,  # s, LTA window (ends where the STA window starts)
    "lowpass": None,  # Hz, zero-phase Butterworth cut-off (order 4, applied forwards-backwards)
    "despike": True,
    "glitch_threshold": 8.0,  # |x - median3| in noise sigmas for a glitch
    # s: bursts of bad samples up to this long (and 64 samples) are glitches too; 3 ms is
    # under a quarter period of the fastest mode of Fig. 12's range (50 Hz: 5 ms), and at a
    # low rate (200 Hz: 5 ms a sample) it leaves single samples only
    "glitch_width": 0.003,
    "sensor_range": None,  # N·m, |x| >= this is clipped
    # "fit" (step + damped modes), "filtered" (the despiked window, low-passed at 100 Hz), or
    # "auto": the fit's curve below `fit_below_snr` dB, the filtered window above (where its
    # noise bias is < 0.5 % and the fit buys nothing); "auto" and "fit" fit every event (the
    # merged-pair check needs the fit's residual), "filtered" none
    "estimator": "auto",
    "fit_below_snr": 45.0,  # dB, 20 log10(max |x - pre| / noise) of the raw window
    # merged_suspect: a second step in the fit residual lowering its RSS by more than this
    # fraction of the raw peak squared (and by 50 noise variances); calibrated: single
    # transients (synthetic and the bundled campaigns) < 0.01, pairs 0.1-0.2 s apart 0.03-0.05
    "merged_fraction": 0.015,
    "modes": "auto",  # damped modes in the fit: int, or "auto" (1..3 until the residual is noise)
    "split_width": 0.1,  # s, envelope window for splitting close events (one 10 Hz period)
    "split_factor": 4.0,  # a rise above 4 x the envelope's low since the last peak: a new event
    "sync_search": 3.0,  # s before the onset searched for the speed synchronisation
    # s: the fitted onset is the centre of the window of +- this holding the most posterior
    # mass (the Bayes decision for "error beyond it"; issue 5's onset tolerance, 5 ms)
    "onset_tolerance": 0.005,
}


# -- the public functions ---------------------------------------------------------------------

def validate_options(options: dict) -> dict:
    """``options`` completed with :data:`DEFAULTS` and checked: a TypeError for an unknown
    name, a ValueError naming the option for an out-of-range value (the checks that do not
    need the recording; the window's sample count and the cut-off against the rate are
    checked by :func:`detect_events`)."""
    unknown = set(options) - set(DEFAULTS)
    if unknown:
        raise TypeError(f"unknown detect_events option(s) {sorted(unknown)}; known: "
                        f"{sorted(DEFAULTS)}")
    opts = dict(DEFAULTS)
    opts.update(options)
    # out-of-range values failed deep inside (window -1: IndexError, 0: LinAlgError) or gave
    # wrong numbers without a word (sensor_range 0: every sample "clipped", amplitude 0)
    positive = ("window", "pre_window", "post_window", "smooth", "baseline", "guard", "hold",
                "rise", "sta", "lta", "split_width", "sync_search", "glitch_threshold")
    for key in positive:
        if not _real(opts[key]) or not float(opts[key]) > 0:
            raise ValueError(f"{key} must be a number > 0, got {opts[key]!r}")
    for key in ("threshold", "sensor_range", "lowpass"):
        if opts[key] is not None and (not _real(opts[key]) or not float(opts[key]) > 0):
            raise ValueError(f"{key} must be a number > 0 (or None), got {opts[key]!r}")
    for key, lo, hi in (("off_fraction", 0.0, 1.0), ("settle_fraction", 0.0, 1.0)):
        if not _real(opts[key]) or not lo < float(opts[key]) <= hi:
            raise ValueError(f"{key} must lie in ({lo:g}, {hi:g}], got {opts[key]!r}")
    for key in ("glitch_width", "merged_fraction"):
        if not _real(opts[key]) or not float(opts[key]) >= 0:
            raise ValueError(f"{key} must be a number >= 0, got {opts[key]!r}")
    if not _real(opts["split_factor"]) or not float(opts["split_factor"]) > 1:
        raise ValueError(f"split_factor must be a number > 1, got {opts['split_factor']!r}")
    if opts["modes"] != "auto" and (not _real(opts["modes"]) or int(opts["modes"]) != opts["modes"]
                                    or int(opts["modes"]) < 1):
        raise ValueError(f"modes must be 'auto' or an integer >= 1, got {opts['modes']!r}")
    return opts


def _real(value) -> bool:
    """A finite real number (bool excluded)."""
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, bool) and math.isfinite(float(value)))


def _short_record_sigma(dev, sigma_s, floor, white, lo, hi, after, hold, lead, edge, x,
                        gain):
    """The statistic's noise sigma in a record short enough to be mostly engagement, and where
    it came from: ``(sigma, source)``.

    Each engagement holds the statistic up for about ``window + baseline + guard`` (the
    trailing baseline catches up with its step only after ``baseline + guard``), so in a
    record shorter than ten of those (7.1 s by default) one or two engagements can be most of
    the statistic, and its MAD is theirs: a 0.3 s record holding a 20 N·m engagement in 0.1
    N·m of noise had a "noise" of 5.9 N·m and no event. Here the candidate stretches, found
    at 8 x the smaller of the MAD and the white-noise level through the statistic
    (``white``), ``lead`` samples before each and ``after`` behind, are left out and the MAD
    is taken over the rest of ``dev[lo:hi]`` (at least 20 samples; else with ``edge``
    samples before each instead of ``lead``): source ``"quiet"``. Else, where the record's
    samples ``x`` before the first candidate (less ``edge``) are 20 or more (one period of
    50 Hz hum), their robust spread through the statistic's white-noise ``gain``: source
    ``"head"``. Else ``sigma_s`` stands: source ``"none"`` (nothing to tell the noise by; an
    engagement may be missed, and :func:`detect_events` says so). Never above ``sigma_s``,
    never below ``floor``; source ``"record"`` where there is no candidate.
    """
    prelim = 8.0 * max(min(sigma_s, white), floor)
    ps, pe, _ = hysteresis_runs(np.abs(dev), prelim, 0.5 * prelim, hold)
    if len(ps) == 0:
        return sigma_s, "record"
    # the lead first as given; where that leaves too little (an engagement in the first
    # ~50 ms of a record a few tenths of a second long, whose rest is all engagement) the
    # smoothing's reach, ``edge`` samples, which is all the statistic's rise can lead by
    for margin in (lead, edge):
        quiet = np.zeros(len(dev), dtype=bool)
        quiet[lo:hi] = True
        for s, e in zip(ps, pe):
            quiet[max(0, s - margin):e + after] = False
        if quiet.sum() >= 20:
            return float(min(sigma_s, max(robust_sigma(dev[quiet]), floor))), "quiet"
    # an engagement less than ~45 ms into a record of a few tenths of a second: the statistic
    # has no quiet stretch (it starts `lo` samples in), but the record's own samples before
    # the engagement are quiet. Their spread, not their neighbours' differences: it holds hum
    # (which those differences cut 3 x at 50 Hz, and the statistic passes almost whole); a
    # sine's MAD-sigma through the white-noise gain is 0.5 x its amplitude, so 8 of them
    # stay 4 x above what hum makes of the statistic (0.9 x its amplitude at 50 Hz)
    head = x[:max(0, int(ps[0]) - edge)]
    head = head[np.isfinite(head)]
    if len(head) >= 20:
        return float(min(sigma_s, max(gain * robust_sigma(head), floor))), "head"
    # no quiet stretch to measure: the white-noise level through the statistic would miss
    # hum (a 50 Hz hum 10 x the noise then made events everywhere), so the MAD stands
    return sigma_s, "none"


def _hum_wave(x, fs, lines, opts, t):
    """The hum of ``x`` (sampled at the times ``t``, s) at the ``lines`` ((Hz, amplitude) from
    the median spectrum; :func:`ingest.hum.hum_estimate`), estimated with the engagements
    left out, and the lines it holds. An engagement oscillating near the hum's frequency
    leaked into a first estimate over the whole record, and its subtraction left a ripple
    around the engagement that held the statistic up from half a second before it (the rise
    gate then dropped the event: 44-50 Hz engagements in 50 Hz hum were missed). The
    stretches the first estimate's statistic holds above 8 sigmas, from ``smooth`` before to
    ``window`` after, are left out of the second.

    A line whose estimate there (between the engagements) is under 0.3 of its amplitude in
    the median spectrum is no line and is dropped: lightly damped engagements (10 % left after
    1-1.5 s) in most spectrum segments (every 4 s) make a narrow peak at their own frequency,
    and subtracted as a line, its estimate across each engagement (from the rings either side)
    took 1-2.5 % off every peak. Their rings leave 0.01-0.2 of the peak between them; a line
    runs on between the engagements (ratio ~1; 0.43 for 0.3 N·m of hum under 20 N·m
    engagements at 50 Hz every 4 s, whose own ringing doubles the spectrum's peak).
    """
    freqs = [f for f, _ in lines]
    wave = hum_estimate(x, fs, freqs, time=t)
    first = x - wave
    m = max(1, int(round(opts["smooth"] * fs)))
    b = max(10, int(round(opts["baseline"] * fs)))
    g = max(1, int(round(opts["guard"] * fs)))
    dev = np.abs(detrended_deviation(first, m, b, g))
    busy = dev > 8.0 * robust_sigma(dev)
    if not busy.any():
        return wave, list(lines)
    # widened: from `smooth` before each busy sample to `window` after it
    before, after = m, int(round(opts["window"] * fs))
    edges = np.diff(np.concatenate(([0], busy.astype(np.int8), [0])))
    keep = np.ones(len(x))
    for s, e in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        keep[max(0, s - before):e + after] = 0.0
    if keep.sum() < 0.25 * len(x):  # mostly busy: nothing to tell the hum by
        return wave, list(lines)
    between = keep > 0
    wave, held = np.zeros(len(x)), []
    for f, a in lines:  # one line at a time: hum_estimate sums them so, in this order
        line = hum_estimate(x, fs, [f], weight=keep, time=t)
        if math.sqrt(2.0 * float(np.mean(np.square(line[between])))) >= 0.3 * a:
            wave += line
            held.append((f, a))
    return wave, held


def _ramp_corners(x, adev, starts, first_on, run_starts, run_ends, *, m, b, g, early, fs):
    """Which candidates (``starts``, ``first_on``: after the split, within the hysteresis runs
    ``run_starts``-``run_ends``) are a corner of a load ramp, not an engagement: a boolean
    array (step 6 of :func:`detect_events`).

    The statistic cancels a straight ramp, not its corner (a change of slope from one sample
    to the next, or over tens of ms): the extrapolated baseline lags it, and the deviation
    grows to 0.042 s x the change of slope 73 ms after it (back to 0 after ``baseline +
    guard``), inside the rise gate whatever the slope; it reaches 8 sigmas at about 92 x the
    noise per second. 30 N·m ramped at 10-50 N·m/s in 0.1 N·m of noise came out as two
    "engagements" of 5-25 N·m, post levels up to 700 N·m, the first unflagged. A candidate is a
    corner where the record from 0.36 s before it (its baseline's reach, and 0.1 s) to 50 ms
    after its end, less its best continuous corner (a line whose slope changes once, sharply,
    rounded or behind a lag, with the knot from 0.1 s before the candidate to 70 ms after its
    "on" crossing: :func:`ingest.trigger.corner_residual`), leaves a statistic below half the
    candidate's own peak. A corner leaves the noise through the statistic (0.03-0.4 of its
    peak in 0.1-1 N·m of noise; docs/detection-accuracy.md, "Load ramps"), or, in noise too
    low to hide how its shape differs from the ones fitted, that difference (under 0.05 of
    its peak in 0.001-0.01 N·m); an engagement leaves 0.75-1 (the corner takes up a little
    of its step, none of its ringing: the synthetic sweep's records at 11-40 dB). A candidate
    less than ``baseline + guard`` + 0.1 s into the record, with too little record before the
    knots to hold the line, is tried against a straight line alone. Candidates whose run
    reaches the record's end are kept: a few ms of an engagement are a corner too.
    """
    n = len(x)
    lead, back = int(round(0.03 * fs)), int(round(0.1 * fs))
    corner = np.zeros(len(starts), dtype=bool)
    for k, (s, f) in enumerate(zip(starts, first_on)):
        s, f = int(s), int(f)
        run = int(np.searchsorted(run_starts, s, side="right")) - 1
        e = int(run_ends[run])
        if k + 1 < len(starts) and starts[k + 1] < e:
            e = int(starts[k + 1])  # split: this candidate ends where the next one starts
        lo = max(0, s - back - g - b - int(round(0.05 * fs)))
        hi = min(n, e + int(round(0.05 * fs)))
        # from the record's start, the statistic's own start (a mean baseline until the
        # record holds a full one), which a record starting on a ramp trips
        a, z = max(s - lead, lo + g + (early if lo == 0 else b)), min(e, hi - m)
        if e >= n - m or z - a < 1:
            # the record ends inside the run (a few ms of an engagement is a corner too), or
            # starts too close before it for the statistic: nothing to tell them apart by
            continue
        # the knot range needs a baseline's length of record before it, as the statistic
        # does, to hold the line: near the record's start, with less, the line tilted into an
        # engagement's step (one 100-170 ms in kept 0.44-0.66 of its peak). A candidate less
        # than `baseline + guard` + 0.1 s into the record is tried against a line alone
        # (0.78-1 of an engagement's peak kept; a record starting on a ramp is a line)
        knot_lo = s - back - lo
        knot_hi = min(hi - 1, f + int(round(0.07 * fs))) - lo if knot_lo >= g + b else knot_lo
        residual = corner_residual(x[lo:hi], knot_lo, knot_hi, fs)
        left_dev = detrended_deviation(residual, m, b, g, early=early)
        left = float(np.max(np.abs(left_dev[a - lo:z - lo])))
        corner[k] = left < 0.5 * float(np.max(adev[s:e]))
    return corner


def detect_events(recording: Recording, *, definition: str = "peak", method: str = "mad",
                  **options) -> pd.DataFrame:
    """Find the engagements in a recording and measure each one.

    Parameters
    ----------
    recording : Recording
        ``data["torque"]`` in N·m; ``speed_drive`` / ``speed_driven`` (rad/s) used when present.
    definition : {"peak", "overshoot", "half_pp"}
        Which amplitude goes into the ``amplitude`` column (all three are always reported).
    method : {"mad", "sta_lta"}
        Trigger: robust-spread threshold on the detrended deviation, or STA/LTA on its square.
    **options
        See :data:`DEFAULTS` (times in s, levels in N·m, ``lowpass`` in Hz). ``threshold`` is in
        robust sigmas of the statistic (``mad``) or an STA/LTA power ratio (``sta_lta``).

    Returns
    -------
    pandas.DataFrame
        One row per event, columns: ``event``, ``onset_time``, ``sync_time``, ``peak_time``,
        ``end_time`` (s), ``pre_level``, ``post_level`` (N·m), ``amplitude`` (by
        ``definition``), ``amplitude_peak``, ``amplitude_overshoot``, ``amplitude_half_pp``
        (N·m), ``duration`` (s, from the onset to the first sample after which |x - post|
        stays below ``settle_fraction`` x the ``definition`` amplitude; NaN when it has not
        by the window's end, or there is no post level), ``noise`` (N·m,
        1.4826 MAD of the pre-event stretch, at least the quantisation noise q / sqrt(12) of a
        reading with resolution q, :func:`ingest.trigger.resolution`),
        ``snr_db`` (20 log10(amplitude_peak / noise)), ``frequency`` (Hz, strongest fitted
        mode), ``fit_rms`` (N·m), ``estimator`` (what the amplitudes were measured on: "fit" or
        "filtered"), flags ``clipped``, ``dropout``, ``overlap`` (the next event starts inside
        the window), ``truncated`` (the record ends inside the window, or starts less than
        50 ms before the event: too little pre-event stretch for the pre level and the noise),
        ``glitch_removed``, ``fit_poor``, ``no_sync``, ``merged_suspect`` (a second step in the
        fit residual: two engagements too close to split, measured as one), ``unloading``
        (the level ends nearer zero than it started, and nearer zero than to where it
        started: a trip or a record's next run, not an engagement taking up load),
        ``unsteady_pre`` (the pre-event level bends away from a straight line, or swings, by
        more than 2 % of the peak amplitude within the window, or the record after the
        window changes slope from the pre stretch's by as much: the level under the peak is
        not known to that; a significant straight line, a load ramp, is followed instead:
        the window is measured with it taken out, and ``pre_level`` and ``post_level`` are
        as at the onset), and ``quality``
        (their names joined by commas). ``df.attrs`` holds ``definition``, ``method``, ``options``, ``threshold``,
        ``statistic_sigma``, ``statistic_sigma_from`` (``"record"``: the whole record's
        MAD; ``"quiet"``: a short record's stretches beside its candidates; ``"head"``: its
        samples before the first candidate; ``"none"``: nothing to tell the noise by, the
        whole record's MAD stands), ``warnings`` (sentences: e.g. that the noise could not be
        estimated apart from a possible engagement, which may then have been missed),
        ``noise_sigma``, ``glitches``, ``hum_lines`` (the (Hz, N·m) lines
        taken out of the measurement), ``hum_lines_in_statistic`` (those taken out of the
        statistic too), ``source``.
    """
    if definition not in DEFINITIONS:
        raise ValueError(f"unknown amplitude definition {definition!r}; choose from {DEFINITIONS}")
    if method not in METHODS:
        raise ValueError(f"unknown detection method {method!r}; choose from {METHODS}")
    opts = validate_options(options)
    if opts["estimator"] not in ("fit", "filtered", "auto"):
        raise ValueError("estimator must be 'fit', 'filtered' or 'auto'")
    if not float(opts["onset_tolerance"]) >= 0.0:
        raise ValueError(f"onset_tolerance must be >= 0 s, got {opts['onset_tolerance']!r}")
    t = recording.time
    x_raw = np.asarray(recording.data["torque"].to_numpy(), dtype=np.float64)  # never written
    n = len(x_raw)
    source = recording.meta.get("source")
    if n < 10:
        raise IngestError(source, f"too few samples ({n}) to look for engagements")
    head_steps = np.diff(t[: min(n, 100_001)])
    dt = float(np.median(head_steps))
    fs = 1.0 / dt
    # the step beyond which a window has a dropout: 1.5 steps, more on a jittery clock, whose
    # scatter is not missing samples (ingest.data_checks.gap_step, as the readers count gaps)
    gap_limit = gap_step(head_steps, dt)[0] if head_steps.max() > 1.5 * dt else 1.5 * dt

    # 0. NaN runs: bridged for the statistic only (the measurement skips them and flags the
    #    event). So are +-inf samples (a DAQ's out-of-range, kept by the readers and reported
    #    as infinite_value): one made the whole statistic NaN and the record's engagements
    #    vanished without a word; the measurement skips them too and flags the event dropout
    #    and clipped. So are an instrument's overflow codes, numbers no torque meter reads
    #    (SCPI's 9.9E37 and 9.91E37, a float32 log's 3.4E38): read as +-inf, since the
    #    statistic's cumulative sum carried 20 of them as 2e39 and lost every later digit of
    #    the torque (the record's later engagements vanished)
    nan_idx = np.flatnonzero(~(np.abs(x_raw) < OVERFLOW_CODE))
    codes = nan_idx[np.isfinite(x_raw[nan_idx])]
    if len(codes):
        x_raw = x_raw.copy()  # the recording's own array is never written
        x_raw[codes] = np.copysign(np.inf, x_raw[codes])
    x = x_raw
    if len(nan_idx):
        if len(nan_idx) == n:
            raise IngestError(source, "the torque channel holds no numbers")
        x = bridge_dropouts(x_raw, nan_idx)

    # 1. glitches
    step = max(1, n // 100_000)  # pairs of neighbours, strided: the white-noise sigma
    sigma_x = robust_sigma(x[1::step] - x[:-1:step]) / math.sqrt(2.0)
    # a quantised reading (ADC counts, a rounded log) whose noise is below its step has a MAD
    # of 0: its noise is taken as the quantisation noise q / sqrt(12) (single-count flips of a
    # quiet reading made dozens of events at "8 sigmas" of a zero spread)
    with np.errstate(invalid="ignore"):  # inf - inf in a run out of range: NaN, ignored
        q_noise = resolution(x_raw[1::step] - x_raw[:-1:step]) / math.sqrt(12.0)
    sigma_x = max(sigma_x, q_noise)
    glitches = np.zeros(0, dtype=np.int64)
    if opts["despike"]:
        # in time, not samples: at 10 kHz a 1 ms burst (what 1 kHz sees as one sample) was an
        # 'engagement' of 6.9 N·m when bursts were capped at 3 samples; at most 64 samples
        width = max(1, min(64, int(math.floor(float(opts["glitch_width"]) * fs + 1e-9))))
        glitches = find_glitches(x, sigma_x, opts["glitch_threshold"], width=width)
        if len(nan_idx):
            # not in or next to a dropout: its tests there compare a real sample with the
            # bridge's line (the first sample after a dropout over a peak was "despiked", and
            # its made-up value went into the fit: 19.55 of 20 N·m)
            near = np.zeros(n, dtype=bool)
            for off in range(-(width + 2), width + 3):
                near[np.clip(nan_idx + off, 0, n - 1)] = True
            glitches = glitches[~near[glitches]]
        if len(glitches):
            if x is x_raw:
                x = x_raw.copy()
            patch_glitches(x, glitches, opts["glitch_threshold"] * sigma_x)
    x_unfiltered = x
    # 2. low-pass
    if opts["lowpass"] is not None:
        cutoff = float(opts["lowpass"])
        if not 0 < cutoff < fs / 2:
            # the rate to 10 digits: ':g' gave 6, so a 1000.0004 Hz file said '(0, 500)' while
            # it took 500 and refused 500.0003
            raise ValueError(f"lowpass cut-off {cutoff} Hz must be below half the measured "
                             f"sample rate ({fs:.10g} Hz / 2 = {fs / 2:.10g} Hz)")
        if cutoff < 1e-4 * fs:
            # scipy's design failed outright ('Singular matrix') near 1e-10 of the rate; far
            # above that a filter settling over 1/cutoff s smears every engagement window
            raise ValueError(f"lowpass cut-off {cutoff:g} Hz is under 1e-4 of the sample rate "
                             f"({1e-4 * fs:.4g} Hz at {fs:.10g} Hz): the filter would take "
                             f"~{1 / cutoff:.3g} s to settle and remove the engagements' 10-50 "
                             "Hz transient itself")
        sos = signal.butter(4, cutoff, fs=fs, output="sos")
        x = signal.sosfiltfilt(sos, x)
        recording.add_processing("lowpass", filter="butterworth", order=4, cutoff_hz=cutoff,
                                 zero_phase=True, function="scipy.signal.sosfiltfilt",
                                 applied_by="ingest.detect_events")

    # 2b. mains hum: taken out of the measurement where it is above half the white noise,
    #     and out of what the statistic sees where it is above twice. Hum passes the
    #     statistic's 5 ms smoothing almost whole (0.9 at 50 Hz) where white noise is cut to
    #     1/sqrt(5), and a sine's MAD-sigma is 1.5 x its RMS: hum of 1/8 of an engagement's
    #     peak (21 dB) hid it, and the record read "no engagement". In the measurement the
    #     fit's modes took it up: at 20 dB with hum of 1.9 noise sigmas the peak was off by up
    #     to 19 % (3 % with it taken out). The statistic keeps weaker hum (which raises its
    #     spread up to 3.7 x): taken out, the statistic's lower spread found the bundled
    #     multi-torque runs' ~1 N·m end-stop contacts as events in 8 runs, not 1. Other
    #     stationary lines are treated alike (a driven shaft's once-per-revolution ripple at
    #     16.7 Hz, 2.5 N·m, hid a 20 N·m engagement; so did a rig's 2 Hz, 5 N·m load swing)
    hum = []
    if sigma_x > 0:
        hum = mains_hum(x, fs, floor=0.5 * sigma_x)
        hum = sorted(hum + stationary_lines(x, fs, 0.5 * sigma_x, known=[f for f, _ in hum]),
                     key=lambda line: -line[1])
    #     None out of the samples bridged across dropouts (step 0): the bridge's straight line
    #     holds no hum, and the hum taken out there left its negative, which the statistic
    #     found as an event at every dropout (1 N·m of hum: 0.2-0.8 N·m 'engagements')
    x_stat, hum_wave, stat_lines = x, None, []
    if hum:
        hum_wave, hum = _hum_wave(x, fs, hum, opts, t)
        hum_wave[nan_idx] = 0.0
        stat_lines = [(f, a) for f, a in hum if a > 2.0 * sigma_x]
        if len(stat_lines) == len(hum):
            x_stat = x - hum_wave
        elif stat_lines:
            wave, stat_lines = _hum_wave(x, fs, stat_lines, opts, t)
            wave[nan_idx] = 0.0
            x_stat = x - wave
        if not hum:
            hum_wave = None

    if int(round(opts["window"] * fs)) < 20:
        raise ValueError(f"window {opts['window']} s holds fewer than 20 samples at "
                         f"{fs:g} Hz: too short to measure an engagement in")
    # 3. the statistic: short moving mean minus trailing extrapolated line
    m = max(1, int(round(opts["smooth"] * fs)))
    b = max(10, int(round(opts["baseline"] * fs)))
    g = max(1, int(round(opts["guard"] * fs)))
    if n <= g + b + m + 2:
        raise IngestError(source, f"recording too short ({n} samples) for a "
                          f"{opts['baseline']} s baseline")
    sub = x[::max(1, n // 1000)]
    # the typical level: the cumulative sum of x - ref rounds less; subtracted (a pass over
    # the record) only where the sum's rounding at the level would come within 1e-6 of the
    # noise through the statistic (a noise-free record, a large offset)
    ref = float(np.median(sub))
    if 4.0 * np.finfo(np.float64).eps * n * abs(ref) < 1e-6 * sigma_x * deviation_gain(m, b, g):
        ref = 0.0
    early = 10  # samples of record before the statistic starts (a mean baseline until b)
    dev = detrended_deviation(x_stat, m, b, g, ref=ref, early=early)
    # the statistic's spread, floored by what the reading can resolve (its quantisation noise
    # through the statistic) and by the sums' rounding: a noise-free or constant record has no
    # spread, and "8 sigmas" of nothing is any rounding error
    sigma_s = robust_sigma(dev)
    floor = max(q_noise * deviation_gain(m, b, g), 1e-300)
    if not sigma_s > 1e-3 * float(np.max(np.abs(sub - ref))):
        # rounding can matter only for a spread within ~1e-9 of the record's range: the bound
        # (a pass over the record) is taken unless the spread is well clear of that
        floor = max(floor, rounding_sigma(x_stat, ref))
    sigma_s = floor if not np.isfinite(sigma_s) else max(sigma_s, floor)
    win = int(round(opts["window"] * fs))
    hold = max(1, int(round(opts["hold"] * fs)))
    sigma_source = "record"
    if n < 10 * (win + b + g):
        sigma_s, sigma_source = _short_record_sigma(
            dev, sigma_s, floor, sigma_x * deviation_gain(m, b, g), g + early,
            n - m + m // 2 + 1, b + g, hold, int(round(0.03 * fs)), m, x_stat,
            deviation_gain(m, b, g))
    warnings = []
    if sigma_source == "none":
        # the statistic's noise is the record's own spread, engagement and all: an engagement
        # there may be missed (it was, without a word, less than ~45 ms into a 0.25-0.4 s
        # record), and the threshold is that of a record of noise as large as the engagement
        warnings.append(f"the noise could not be estimated apart from a possible engagement "
                        f"(fewer than 20 quiet samples of {n}): the threshold was set from the "
                        f"whole record's spread ({sigma_s:.3g} N·m through the statistic), and "
                        "an engagement in it may have been missed")
    if method == "mad":
        thr = 8.0 if opts["threshold"] is None else float(opts["threshold"])
        stat = np.abs(dev)  # in N·m: thresholds scaled instead of the array
        on, off = thr * sigma_s, opts["off_fraction"] * thr * sigma_s
    else:
        thr = 25.0 if opts["threshold"] is None else float(opts["threshold"])
        cf = np.square(dev / sigma_s)
        # cf is 1 on average in noise (dev / its robust sigma, squared): the LTA is seeded with
        # 1 before the record and over the first g + early samples, where the statistic does not
        # exist yet, so that STA/LTA works from the start (an engagement at 0.5 s is found)
        cf[:g + early] = 1.0
        stat = sta_lta(cf, max(1, int(round(opts["sta"] * fs))),
                       max(2, int(round(opts["lta"] * fs))), seed=1.0)
        on, off = thr, opts["off_fraction"] * thr
    starts, ends, first_on = hysteresis_runs(stat, on, off, hold)
    # rise gate: the largest |dev| of an engagement comes within `rise` s of its start
    rise = int(round(opts["rise"] * fs))
    keep = []
    for s, e in zip(starts, ends):
        seg = np.abs(dev[s:e])
        keep.append(int(np.argmax(seg)) <= rise + (m // 2) or
                    seg[: rise + 1].max() >= 0.5 * seg.max())
    keep = np.asarray(keep, dtype=bool)
    starts, ends, first_on = starts[keep], ends[keep], first_on[keep]
    # an engagement starting while the previous one still rings is a second event, not part of
    # the first (reported with `overlap`, never merged)
    starts_run = starts
    starts, first_on = split_runs(stat if method == "mad" else np.abs(dev), starts, ends, first_on,
                                  on=8.0 * sigma_s, width=int(round(opts["split_width"] * fs)),
                                  factor=opts["split_factor"], rise=rise,
                                  lead=int(round(0.02 * fs)))
    # 6. a load ramp's corner is no engagement
    corner = _ramp_corners(x_stat, np.abs(dev), starts, first_on, starts_run, ends, m=m, b=b,
                           g=g, early=early, fs=fs)
    starts, first_on = starts[~corner], first_on[~corner]

    channels = speed_channels(recording)
    if hum_wave is not None:
        # measured without the hum: in the window it was e.g. a 2.5 N·m sine on a 20 N·m
        # peak (a 47 Hz engagement in 50 Hz hum measured 17 N·m, the fit's modes taking it)
        x, x_unfiltered = x - hum_wave, x_unfiltered - hum_wave
    rows = [
        measure_event(k, s, f_on, starts, t, x, x_raw, glitches, recording, opts,
                 definition, dt, sigma_x, x_unfiltered, channels, noise_floor=q_noise,
                 gap_limit=gap_limit, hum=hum_wave)
        for k, (s, f_on) in enumerate(zip(starts, first_on))
    ]
    # an engagement needs a catching-up of its own: a transient whose synchronisation is the
    # previous event's (no new catching-up between them, e.g. the end-stop contact at t2 half a
    # second after the impact) is kept, flagged no_sync
    for prev, row in zip(rows, rows[1:]):
        if np.isfinite(row["sync_time"]) and row["sync_time"] <= prev["onset_time"]:
            row["sync_time"], row["no_sync"] = float("nan"), True
            row["quality"] = ",".join(f for f in FLAGS if row[f])
    df = pd.DataFrame(rows, columns=COLUMNS)
    df.attrs.update({
        "definition": definition,
        "method": method,
        "options": {k: v for k, v in opts.items()},
        "threshold": thr,
        "statistic_sigma": float(sigma_s),
        "statistic_sigma_from": sigma_source,
        "warnings": warnings,
        "noise_sigma": float(sigma_x),
        "glitches": int(len(glitches)),
        "hum_lines": [(round(f, 3), a) for f, a in hum],
        "hum_lines_in_statistic": [(round(f, 3), a) for f, a in stat_lines],
        "source": source,
        "columns": dict(COLUMN_UNITS),
    })
    recording.add_processing("detect_events", definition=definition, method=method,
                             threshold=thr, events=int(len(df)), glitches=int(len(glitches)),
                             hum_lines_removed_hz=[round(f, 3) for f, _ in hum],
                             **{k: v for k, v in opts.items() if k != "threshold"})
    return df


def detect_campaign(paths_or_recordings, *, definition: str = "peak", method: str = "mad",
                    read_options: dict | None = None, **options) -> pd.DataFrame:
    """Events of many recordings in one table, with ``file`` and ``event`` columns first.

    Parameters
    ----------
    paths_or_recordings : iterable of path or Recording
        Paths are read with :func:`ingest.read` (content sniffing).
    definition, method, **options
        As :func:`detect_events`.
    read_options : dict, optional
        Passed to :func:`ingest.read`.

    Returns
    -------
    pandas.DataFrame
        The rows of every recording's :func:`detect_events`, ``file`` (the path as given, or the
        recording's ``meta["source"]``) and ``event`` (0-based within the file) first.
        ``attrs["files"]`` maps each file to its own attrs (with the number of events).
    """
    frames = []
    per_file = {}
    for i, item in enumerate(paths_or_recordings):
        if isinstance(item, Recording):
            rec = item
            name = str(item.meta.get("source") or f"recording[{i}]")
        else:
            from ingest.formats import read  # the format-sniffing reader

            rec = read(item, **(read_options or {}))
            name = str(item)
        df = detect_events(rec, definition=definition, method=method, **options)
        per_file[name] = dict(df.attrs, events=int(len(df)))
        df = df.copy()
        df.insert(0, "file", name)
        frames.append(df)
    if frames:
        out = pd.concat(frames, ignore_index=True)
    else:
        out = pd.DataFrame(columns=["file"] + COLUMNS)
    out.attrs.update({"definition": definition, "method": method, "options": dict(options),
                      "files": per_file})
    return out
