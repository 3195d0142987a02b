"""The speed synchronisation of an engagement: the moment the driving side of the clutch catches
the driven side (``speed_drive`` reaches ``speed_driven``), found before the torque onset that
:mod:`ingest.events` detected. The pawls of the SSS clutch reach their meshing position when
the driving end's speed exceeds the driven end's, after a further random angle phi_r (paper,
Sect. 2.3, Eq. (18)): the catching-up comes first, the impact after it.
"""

from __future__ import annotations

import math

import numpy as np

from ingest.recording import Recording
from ingest.trigger import robust_sigma


def speed_channels(recording: Recording):
    """(|speed_drive|, |speed_driven|) as arrays, or None without them (read once per record).

    A channel with no number in it (all NaN: a sensor not connected) is no channel: with it
    every event was flagged ``no_sync``, as if the speeds had been seen not to catch up.
    Magnitudes: shafts turning the negative way, or an encoder mounted the other way round,
    read negative speeds, whose driving side "catching up" from below was never seen (every
    event flagged ``no_sync``); the clutch engages when the driving side's speed reaches the
    driven side's, whichever sign the channels count it with.
    """
    data = recording.data
    if "speed_drive" not in data.columns or "speed_driven" not in data.columns:
        return None
    pair = np.abs(data["speed_drive"].to_numpy()), np.abs(data["speed_driven"].to_numpy())
    if any(not np.isfinite(v).any() for v in pair):
        return None
    return pair


def sync_time(recording: Recording, onset: float, peak_time: float, search: float,
              speeds=False) -> tuple[float, bool]:
    """Speed synchronisation before ``onset``: the time (s) at which ``speed_drive`` catches
    ``speed_driven`` (the driving side, slower before, reaches the driven side's speed).

    Returns ``(time, no_sync)``: NaN and False without speed channels; NaN and True when the
    speeds are there but no catching-up is seen in the ``search`` seconds before the onset.

    The difference ``d = drive - driven`` is smoothed over 20 ms (a centred moving mean). The
    approach is the stretch up to the LAST sample where the smoothed difference is clearly
    negative (5 of its own sigmas) before the peak: earlier stretches (a previous engagement's
    hold) do not matter. The time is the zero of a straight line fitted to the raw difference
    over that approach, ending half a smoothing length before its last clearly negative sample
    (so that a kink at synchronisation, where the sides lock and ``d`` goes flat, does not bend
    the fit) and long enough for the line to rise 20 noise sigmas (20 ms to 0.5 s): the approach
    is an acceleration ramp of the free driving side, so a line is its first-order model, and a
    slow approach (a few rad/s^2) needs a long fit to beat the speed noise.

    ``search``: seconds before the onset searched (``detect_events``' ``sync_search``);
    ``speeds``: the arrays of :func:`speed_channels` (None: the recording has none), or False
    to read them here.
    """
    if speeds is False:
        speeds = speed_channels(recording)
    if speeds is None:
        return float("nan"), False
    t = recording.time
    lo = int(np.searchsorted(t, onset - search))
    hi = int(np.searchsorted(t, peak_time, side="right"))
    d = speeds[0][lo:hi] - speeds[1][lo:hi]
    ts = t[lo:hi]
    ok = np.isfinite(d)
    if ok.sum() < 50:
        return float("nan"), True
    gappy = not ok.all()
    d, ts = d[ok], ts[ok]
    n = len(d)
    dt = float(ts[-1] - ts[0]) / (n - 1) if not gappy else float(np.median(np.diff(ts)))
    m = max(3, int(round(0.02 / dt)))
    h = m // 2
    sm = np.convolve(d, np.ones(m) / m, mode="same")
    sm[:h] = sm[h]  # edges: hold the first / last full mean
    sm[n - h:] = sm[n - h - 1]
    sigma = max(robust_sigma(d - sm), 1e-9)  # noise of one sample of d
    sigma_sm = sigma / math.sqrt(m)  # of the smoothed difference (white-noise approximation)
    neg = np.flatnonzero(sm < -5.0 * sigma_sm)
    if len(neg) == 0 or neg[-1] >= n - h - 1:
        return float("nan"), True  # never behind, or still behind at the peak
    last = int(neg[-1])
    up = last + int(np.argmax(sm[last:] >= 0.0)) if (sm[last:] >= 0.0).any() else last + h
    b = last - h
    k = min(b, max(m, int(round(0.1 / dt))))
    slope = (sm[b] - sm[b - k]) / (k * dt) if k > 0 else 0.0
    if b > 3 and slope > 0:
        w = int(round(np.clip(20.0 * sigma / slope, 0.02, 0.5) / dt))
        a = max(0, b - w)
        if b - a >= 3:
            # straight line by its closed form (np.polyfit's overhead was most of this call)
            u = ts[a:b + 1] - ts[b]
            v = d[a:b + 1]
            um, vm = u.mean(), v.mean()
            uu = u - um
            s1 = float(uu @ (v - vm)) / float(uu @ uu)
            icpt = vm - s1 * um
            zero = float(ts[b] - icpt / s1) if s1 > 0 else float("nan")
            if ts[a] <= zero <= ts[min(n - 1, up + h)]:
                return zero, False
    return float(ts[up]), False
