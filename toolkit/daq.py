"""The simulated recording chain of the example bench: torque meter, speed sensors and DAQ.

This is the part of the example-data generator (:mod:`toolkit.synth`) that turns the bench's
*true* torque at the torque meter and the true shaft speeds into what a 1 kHz DAQ writes to disk.
Nothing here is a model of the clutch; it is a model of the measurement. Every effect is
listed in ``docs/example-data.md`` with its value and where the value comes from.

The chain, in the order a signal meets it (:func:`record`):

1. **Torque-meter bandwidth**: a 2nd-order Butterworth low-pass, cut-off
   ``SensorChain.meter_cutoff`` (200 Hz, assumed: a strain-gauge shaft meter with its amplifier's
   output filter; the paper does not state it), applied to the truth on its fine time grid with
   :func:`scipy.signal.sosfilt` (bilinear transform at the fine rate, so accurate well below it).
2. **Sampling at 1 kHz** (Table 3) with clock jitter: sample ``k`` is taken at
   ``k / rate + e_k``, ``e_k`` Gaussian with standard deviation ``jitter_std`` (20 µs, assumed),
   truncated to ±5 σ so that time stays increasing. The written time stamps are these instants
   (a host-clocked DAQ); the values are the truth interpolated linearly at them.
3. **Additive sensor effects** at the sampling instants: white noise ``noise_std``, mains hum at
   ``hum_frequency`` (50 Hz) with amplitude ``hum_amplitude`` and a random phase, and a slow zero
   drift (random offset ``drift_offset_std`` plus a random slope ``drift_slope_std`` per second).
4. **Range**: the meter is rated 200 N·m (Table 3); its ±10 V output spans ±``meter_range`` and
   the amplifier saturates there: readings are clipped to ±``meter_range``.
5. **Quantisation**: the DAQ digitises ±``adc_range`` at ``adc_bits`` bits (16 bit over
   ±200 N·m: one step is 400 / 2**16 = 0.0061 N·m), rounding to the nearest code.
6. **Glitches**: single-sample transmission errors, a Poisson number per file with rate
   ``glitch_rate`` per second, each replacing one torque sample by a spike of
   ±``glitch_size`` (uniform between the two bounds) away from the true reading.
7. **Dropouts**: with probability ``dropout_probability`` per file, one run of
   ``dropout_samples`` samples is lost, either as NaN in every channel or as rows missing from the
   file (a gap in time), the two equally likely.

Glitches and dropouts are placed outside the ``protect`` windows that the caller passes (the
engagement windows), so that every labelled engagement stays measurable; each one injected is
returned in :attr:`DaqOutput.defects` (and the generator writes it to the manifest).

Speed channels (``speed_drive``, ``speed_driven``, rad/s) get their own chain: a 1st-order
low-pass at ``speed_cutoff`` (the drive's speed estimate), white noise ``speed_noise_std``, and
quantisation to ``speed_resolution``.

All randomness comes from the :class:`numpy.random.Generator` the caller passes, drawn in a fixed
order, so one seed gives the same recording bit for bit.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import hashlib

import numpy as np
import pandas as pd
from scipy import signal

from ingest.recording import Recording

__all__ = ["DECIMALS", "SensorChain", "DaqOutput", "data_sha256", "meter_response", "record",
           "to_recording"]

#: Decimals written: time to 1 µs (the DAQ's time-stamp resolution), torque to 1e-4 N·m (finer
#: than one DAQ step of 0.0061 N·m, so nothing is lost), speeds to 1e-3 rad/s (their
#: resolution). Rounding to decimals also keeps the CSV text short (shortest round-trip repr).
DECIMALS = {"time": 6, "torque": 4, "speed": 3}


@dataclass(frozen=True)
class SensorChain:
    """Settings of the simulated measurement chain (SI units; see the module docstring).

    Attributes
    ----------
    rate : float, Hz
        DAQ sampling rate. 1000 Hz: Table 3, "Sampling rate/Hz 1 000".
    meter_cutoff : float, Hz
        −3 dB cut-off of the torque meter's 2nd-order Butterworth response. 200 Hz, assumed
        (the paper gives no bandwidth; 200 Hz keeps the 15-50 Hz shaft modes within 0.3 dB and
        is below the 500 Hz Nyquist frequency, as an anti-alias filter must be).
    meter_order : int
        Order of the meter's Butterworth response (2, assumed).
    meter_range : float, N·m
        Saturation of the meter's output: ±200 N·m, Table 3 "Rated torque/(N·m) 200" (the
        table's equipment column is lost in the paper's text; why this row is read as the
        meter's is in data/paper/reported.toml).
    adc_bits : int
        DAQ resolution, 16 bit (assumed; a common bench DAQ card).
    adc_range : float, N·m
        Full scale of the DAQ in torque units, ±200 N·m (the meter's ±10 V span, assumed).
    noise_std : float, N·m
        White sensor noise, 0.10 N·m (assumed: 0.05 % of the range).
    hum_amplitude, hum_frequency : float, N·m and Hz
        Mains pick-up, 0.15 N·m at 50 Hz (assumed; 50 Hz mains as in China, where the bench is).
    drift_offset_std : float, N·m
        Standard deviation of the zero offset per file, 0.2 N·m (assumed).
    drift_slope_std : float, N·m/s
        Standard deviation of the zero drift rate per file, 0.05 N·m/s (assumed).
    jitter_std : float, s
        Sampling-instant jitter, 20 µs (assumed).
    glitch_rate : float, 1/s
        Expected single-sample glitches per second of recording, 0.15 (assumed).
    glitch_size : (float, float), N·m
        Bounds of a glitch's size (uniform), 15 to 60 N·m, sign random (assumed).
    dropout_probability : float
        Probability that a file has one dropout, 0.25 (assumed).
    dropout_samples : (int, int)
        Bounds of a dropout's length in samples (uniform integers, inclusive), 5 to 40.
    speed_cutoff : float, Hz
        1st-order low-pass of the speed estimates, 100 Hz (assumed).
    speed_noise_std : float, rad/s
        White noise of the speed channels, 0.02 rad/s (assumed).
    speed_resolution : float, rad/s
        Quantisation step of the speed channels, 0.001 rad/s (assumed).
    """

    rate: float = 1000.0
    meter_cutoff: float = 200.0
    meter_order: int = 2
    meter_range: float = 200.0
    adc_bits: int = 16
    adc_range: float = 200.0
    noise_std: float = 0.10
    hum_amplitude: float = 0.15
    hum_frequency: float = 50.0
    drift_offset_std: float = 0.2
    drift_slope_std: float = 0.05
    jitter_std: float = 20e-6
    glitch_rate: float = 0.15
    glitch_size: tuple[float, float] = (15.0, 60.0)
    dropout_probability: float = 0.25
    dropout_samples: tuple[int, int] = (5, 40)
    speed_cutoff: float = 100.0
    speed_noise_std: float = 0.02
    speed_resolution: float = 0.001

    @property
    def lsb(self) -> float:
        """One DAQ step in N·m: 2·adc_range / 2**adc_bits."""
        return 2.0 * self.adc_range / 2.0**self.adc_bits

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["lsb"] = self.lsb
        out["units"] = {"rate": "Hz", "meter_cutoff": "Hz", "meter_range": "N·m",
                        "adc_range": "N·m", "noise_std": "N·m", "hum_amplitude": "N·m",
                        "hum_frequency": "Hz", "drift_offset_std": "N·m",
                        "drift_slope_std": "N·m/s", "jitter_std": "s", "glitch_rate": "1/s",
                        "glitch_size": "N·m", "dropout_samples": "samples",
                        "speed_cutoff": "Hz", "speed_noise_std": "rad/s",
                        "speed_resolution": "rad/s", "lsb": "N·m"}
        return out


@dataclass(frozen=True)
class DaqOutput:
    """What the DAQ wrote: sample times and channels, plus the defects injected.

    Attributes
    ----------
    time : (n,) float64, s
        Sample instants from the start of the recording (strictly increasing; rows lost in a
        dropout are absent).
    torque : (n,) float64, N·m
        Torque-meter reading (NaN in a NaN dropout).
    speed_drive, speed_driven : (n,) float64, rad/s
        Speed channels of the engaging and driven sides of the clutch.
    meter : (m,) float64, N·m
        The truth after the meter's bandwidth only, on the fine grid of the input (no noise, no
        clipping): what an ideal DAQ would see.
    defects : list of dict
        Each glitch and dropout injected: ``{"kind": "glitch"|"nan_dropout"|"missing_samples",
        "time": s, "samples": n, ...}``.
    offset, slope, hum_phase : float
        The zero offset (N·m), drift rate (N·m/s) and hum phase (rad) drawn.
    clipped : int
        Number of samples clipped at the meter's range.
    """

    time: np.ndarray
    torque: np.ndarray
    speed_drive: np.ndarray
    speed_driven: np.ndarray
    meter: np.ndarray
    defects: list = field(default_factory=list)
    offset: float = 0.0
    slope: float = 0.0
    hum_phase: float = 0.0
    clipped: int = 0


def meter_response(torque: np.ndarray, dt: float, chain: SensorChain = SensorChain()) -> np.ndarray:
    """The torque meter's finite bandwidth applied to a truth trace on a fine uniform grid.

    Parameters
    ----------
    torque : (..., m) array, N·m
        True torque at the meter, time along the last axis, step ``dt``; the trace is taken to
        have been at its first value forever before (the filter starts in that steady state).
    dt : float, s
        Grid step (much smaller than 1 / meter_cutoff; the generator uses 1e-4 s).
    chain : SensorChain

    Returns
    -------
    ndarray, N·m
        Same shape: ``chain.meter_order``-th order Butterworth low-pass at ``chain.meter_cutoff``.
    """
    torque = np.asarray(torque, dtype=np.float64)
    fs = 1.0 / dt
    if chain.meter_cutoff >= 0.5 * fs:
        raise ValueError(f"meter cut-off {chain.meter_cutoff} Hz is not below the grid's Nyquist "
                         f"frequency {0.5 * fs} Hz")
    sos = signal.butter(chain.meter_order, chain.meter_cutoff, btype="low", fs=fs, output="sos")
    zi = signal.sosfilt_zi(sos)  # steady state for a unit input
    shape = (sos.shape[0],) + torque.shape[:-1] + (2,)
    zi_full = np.broadcast_to(zi.reshape((sos.shape[0],) + (1,) * (torque.ndim - 1) + (2,)),
                              shape) * torque[..., :1]
    out, _ = signal.sosfilt(sos, torque, axis=-1, zi=zi_full)
    return out


def _first_order(x: np.ndarray, cutoff: float, dt: float) -> np.ndarray:
    b, a = signal.butter(1, cutoff, btype="low", fs=1.0 / dt)
    zi = signal.lfilter_zi(b, a) * x[0]
    return signal.lfilter(b, a, x, zi=zi)[0]


def _allowed(times: np.ndarray, protect) -> np.ndarray:
    ok = np.ones(times.shape, dtype=bool)
    for a, b in protect:
        ok &= ~((times >= a) & (times <= b))
    return ok


def record(
    t_fine: np.ndarray,
    torque: np.ndarray,
    speed_drive: np.ndarray,
    speed_driven: np.ndarray,
    rng: np.random.Generator,
    *,
    chain: SensorChain = SensorChain(),
    protect: list[tuple[float, float]] | tuple = (),
) -> DaqOutput:
    """Record the true signals through the simulated meter and DAQ.

    Parameters
    ----------
    t_fine : (m,) float64, s
        Uniform fine time grid of the truth, starting at 0 (the start of the recording).
    torque : (m,) float64, N·m
        True torque at the meter on ``t_fine``.
    speed_drive, speed_driven : (m,) float64, rad/s
        True speeds of the engaging and driven sides of the clutch on ``t_fine``.
    rng : numpy.random.Generator
        Source of every random draw (drawn in a fixed order: jitter, noise, hum phase, drift,
        speed noise, glitches, dropout).
    chain : SensorChain
    protect : sequence of (start, end), s
        Windows in which no glitch or dropout is placed.

    Returns
    -------
    DaqOutput
    """
    t_fine = np.asarray(t_fine, dtype=np.float64)
    dt = float(t_fine[1] - t_fine[0])
    meter = meter_response(torque, dt, chain)
    drive = _first_order(np.asarray(speed_drive, dtype=np.float64), chain.speed_cutoff, dt)
    driven = _first_order(np.asarray(speed_driven, dtype=np.float64), chain.speed_cutoff, dt)

    step = 1.0 / chain.rate
    n = int(np.floor((t_fine[-1] - 5 * chain.jitter_std) / step)) + 1
    jitter = np.clip(rng.normal(0.0, chain.jitter_std, n), -5 * chain.jitter_std,
                     5 * chain.jitter_std)
    t = np.arange(n) * step + jitter
    t[0] = max(t[0], 0.0)
    noise = rng.normal(0.0, chain.noise_std, n)
    hum_phase = float(rng.uniform(0.0, 2 * np.pi))
    offset = float(rng.normal(0.0, chain.drift_offset_std))
    slope = float(rng.normal(0.0, chain.drift_slope_std))
    speed_noise = rng.normal(0.0, chain.speed_noise_std, (2, n))

    reading = (np.interp(t, t_fine, meter) + noise
               + chain.hum_amplitude * np.sin(2 * np.pi * chain.hum_frequency * t + hum_phase)
               + offset + slope * t)
    clipped = int(np.count_nonzero(np.abs(reading) > chain.meter_range))
    reading = np.clip(reading, -chain.meter_range, chain.meter_range)
    half = 2 ** (chain.adc_bits - 1)
    codes = np.clip(np.rint(reading / chain.lsb), -half, half - 1)
    reading = codes * chain.lsb

    res = chain.speed_resolution
    sd = np.rint((np.interp(t, t_fine, drive) + speed_noise[0]) / res) * res
    sn = np.rint((np.interp(t, t_fine, driven) + speed_noise[1]) / res) * res

    defects: list[dict[str, Any]] = []
    allowed = np.flatnonzero(_allowed(t, protect))
    n_glitch = int(rng.poisson(chain.glitch_rate * t[-1]))
    if n_glitch and len(allowed):
        where = np.sort(rng.choice(allowed, size=min(n_glitch, len(allowed)), replace=False))
        sizes = rng.uniform(*chain.glitch_size, len(where)) * rng.choice([-1.0, 1.0], len(where))
        for i, s in zip(where, sizes):
            value = float(np.clip(np.rint((reading[i] + s) / chain.lsb), -half, half - 1)
                          * chain.lsb)
            defects.append({"kind": "glitch", "time": float(t[i]), "samples": 1,
                            "channel": "torque", "size": float(value - reading[i])})
            reading[i] = value

    keep = np.ones(n, dtype=bool)
    if rng.uniform() < chain.dropout_probability:
        length = int(rng.integers(chain.dropout_samples[0], chain.dropout_samples[1] + 1))
        missing = bool(rng.uniform() < 0.5)
        # a start whose whole run lies outside the protected windows and inside the file
        starts = np.arange(1, n - length - 1)
        ok = np.ones(len(starts), dtype=bool)
        free = _allowed(t, protect)
        run_ok = np.convolve(free.astype(int), np.ones(length, dtype=int), "valid") == length
        ok &= run_ok[starts]
        candidates = starts[ok]
        if len(candidates):
            s = int(rng.choice(candidates))
            run = slice(s, s + length)
            # a glitch that a dropout swallows is no longer in the file
            defects = [d for d in defects if not (t[s] <= d["time"] <= t[s + length - 1])]
            if missing:
                keep[run] = False
                defects.append({"kind": "missing_samples", "time": float(t[s]),
                                "end": float(t[s + length - 1]), "samples": length})
            else:
                reading[run] = np.nan
                sd[run] = np.nan
                sn[run] = np.nan
                defects.append({"kind": "nan_dropout", "time": float(t[s]),
                                "end": float(t[s + length - 1]), "samples": length})
    defects.sort(key=lambda d: d["time"])
    return DaqOutput(time=t[keep], torque=reading[keep], speed_drive=sd[keep],
                     speed_driven=sn[keep], meter=meter, defects=defects, offset=offset,
                     slope=slope, hum_phase=hum_phase, clipped=clipped)


def to_recording(out: DaqOutput, header: dict | None = None) -> Recording:
    """The DAQ output as a :class:`~ingest.recording.Recording`, rounded to :data:`DECIMALS`.

    Channels ``torque`` (N·m), ``speed_drive`` and ``speed_driven`` (rad/s); ``nominal_rate``
    1000 Hz; ``header`` is kept as the recording's file header (CSV preamble, MCAP metadata).
    """
    time = np.round(out.time, DECIMALS["time"])
    data = pd.DataFrame({"torque": np.round(out.torque, DECIMALS["torque"]),
                         "speed_drive": np.round(out.speed_drive, DECIMALS["speed"]),
                         "speed_driven": np.round(out.speed_driven, DECIMALS["speed"])},
                        index=pd.Index(time, dtype=np.float64, name="time"))
    channels = {c: {"source": c, "unit": u, "si_unit": u}
                for c, u in (("torque", "N·m"), ("speed_drive", "rad/s"),
                             ("speed_driven", "rad/s"))}
    return Recording(data, {"format": "simulated", "nominal_rate": 1000.0, "channels": channels,
                            "header": dict(header or {})})


def data_sha256(recording: Recording) -> str:
    """SHA-256 of a recording's content: time and each channel as little-endian float64.

    The same for a CSV and an MCAP file of one run (both round-trip exactly), and independent of
    metadata that a writer stamps (the MCAP writer records when and where it wrote).
    """
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(recording.time, dtype="<f8").tobytes())
    for c in recording.data.columns:
        h.update(str(c).encode())
        h.update(np.ascontiguousarray(recording.data[c].to_numpy(), dtype="<f8").tobytes())
    return h.hexdigest()
