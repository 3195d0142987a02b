"""The one amplitude function (ingest.amplitude) on traces with amplitudes known in closed form.

Definitions (docs/amplitude.md): peak = max |x - pre|, overshoot = max |x - post|,
half_pp = (max x - min x) / 2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ingest import AMPLITUDE_DEFINITIONS, amplitude, peak_index


def test_definitions_named_in_order():
    assert AMPLITUDE_DEFINITIONS == ("peak", "overshoot", "half_pp")


def test_hand_computed_window():
    # pre 1, post 2; extremes 5 and -4
    x = np.array([1.0, 1.0, 5.0, -4.0, 2.0, 2.0])
    assert amplitude(x, "peak", pre=1.0, post=2.0) == pytest.approx(5.0, abs=0)  # |-4 - 1|
    assert amplitude(x, "overshoot", pre=1.0, post=2.0) == pytest.approx(6.0, abs=0)  # |-4 - 2|
    assert amplitude(x, "half_pp") == pytest.approx(4.5, abs=0)  # (5 + 4) / 2
    assert peak_index(x, "peak", pre=1.0) == 3
    assert peak_index(x, "overshoot", post=2.0) == 3
    assert peak_index(x, "half_pp") == 3  # the extreme farther from the pre level (1)
    assert peak_index(x, "half_pp", pre=2.5) == 3  # |-4 - 2.5| > |5 - 2.5|
    assert peak_index(x, "half_pp", pre=0.0) == 2  # |5| > |-4|


@pytest.mark.parametrize("definition", ["peak", "overshoot", "half_pp"])
def test_the_peak_sample_does_not_depend_on_the_meters_sign(definition):
    """A meter mounted the other way round reads -x: for half_pp the peak sample was the
    maximum, i.e. the pre level at the window's start on a negative-going engagement (its
    peak_time the onset), where the positive one's was its peak."""
    t = np.arange(500) / 1000.0
    x = np.where(t > 0.01, 12.0 - 12.0 * np.exp(-15.0 * t) * np.cos(2 * np.pi * 25.0 * t), 0.0)
    for pre, post in ((None, None), (0.0, 12.0)):
        up = peak_index(x, definition, pre=pre, post=post)
        down = peak_index(-x, definition, pre=None if pre is None else -pre,
                          post=None if post is None else -post)
        assert up == down


def test_default_levels_are_first_and_last_sample():
    x = np.array([0.5, 3.0, -1.0, 1.5])
    assert amplitude(x, "peak") == pytest.approx(2.5, abs=1e-15)  # |3 - 0.5|
    assert amplitude(x, "overshoot") == pytest.approx(2.5, abs=1e-15)  # |-1 - 1.5|


def _from_rest(level, s, w, dt=1e-5, span=1.0):
    """x(t) = L (1 - exp(-s t) cos(w t)): a lightly damped response from rest, zero at t = 0.

    Its first extremum is where tan(w t) = -s / w, t* = (pi - phi) / w with phi = atan(s / w), at
    x* = L (1 + exp(-s t*) cos(phi)); the minimum over t >= 0 is x(0) = 0. The window starts at
    the pre level, so max |x - post| is the larger of the overshoot x* - L and the step |L|.
    """
    t = np.arange(0.0, span, dt)
    x = level * (1.0 - np.exp(-s * t) * np.cos(w * t))
    phi = math.atan(s / w)
    t_star = (math.pi - phi) / w
    over = level * math.exp(-s * t_star) * math.cos(phi)
    return t, x, level + over, over, t_star


@pytest.mark.parametrize("level, s, f",
                         [(6.0, 15.35, 20.0), (-40.0, 30.0, 45.0), (12.0, 5.0, 10.0)])
def test_closed_form_response_from_rest(level, s, f):
    t, x, peak, over, t_star = _from_rest(level, s, 2 * math.pi * f)
    # the dense sampling (10 us) puts the sampled maximum within (w dt)^2 / 2 relative of the
    # continuous one
    tol = 1e-6
    assert amplitude(x, "peak", pre=0.0) == pytest.approx(abs(peak), rel=tol)
    assert amplitude(x, "overshoot", post=level) == pytest.approx(max(abs(over), abs(level)),
                                                                   rel=tol)
    # over the settling alone (from the first extremum on) it is the overshoot itself
    after = t >= t_star - 1e-4
    assert amplitude(x[after], "overshoot", post=level) == pytest.approx(abs(over), rel=tol)
    assert amplitude(x, "half_pp") == pytest.approx(abs(peak) / 2.0, rel=tol)
    assert t[peak_index(x, "peak", pre=0.0)] == pytest.approx(t_star, abs=2e-5)
    # a model response from rest: the peak definition needs no pre level (first sample is 0)
    assert amplitude(x, "peak") == pytest.approx(abs(peak), rel=tol)


def test_peak_and_half_pp_differ_by_about_half_on_a_fig12_shape():
    # the point: on a step-plus-overshoot trace the two definitions differ widely
    _, x, peak, _, _ = _from_rest(6.0, math.log(10) / 0.15, 2 * math.pi * 20.0)
    a_peak, a_half = amplitude(x, "peak", pre=0.0), amplitude(x, "half_pp")
    assert a_half / a_peak == pytest.approx(0.5, rel=1e-6)


def test_batch_along_axis_matches_rows():
    rng = np.random.default_rng(4)
    x = rng.standard_normal((3, 5, 200))
    pre = rng.standard_normal((3, 5))
    post = rng.standard_normal((3, 5))
    for d in AMPLITUDE_DEFINITIONS:
        batch = amplitude(x, d, pre=pre, post=post)
        assert batch.shape == (3, 5)
        for i in range(3):
            for j in range(5):
                ref = amplitude(x[i, j], d, pre=pre[i, j], post=post[i, j])
                assert batch[i, j] == pytest.approx(float(ref), abs=0)
        # time on axis 0
        moved = amplitude(np.moveaxis(x, -1, 0), d, pre=pre, post=post, axis=0)
        np.testing.assert_array_equal(moved, batch)


def test_nan_samples_ignored_and_all_nan_gives_nan():
    x = np.array([0.0, 2.0, np.nan, -1.0, 0.5])
    assert amplitude(x, "peak", pre=0.0) == pytest.approx(2.0, abs=0)
    assert amplitude(x, "half_pp") == pytest.approx(1.5, abs=0)
    assert peak_index(x, "peak", pre=0.0) == 1
    assert np.isnan(amplitude(np.full(4, np.nan), "peak", pre=0.0))


def test_bad_definition_and_empty_window():
    with pytest.raises(ValueError, match="unknown amplitude definition 'rms'"):
        amplitude([1.0, 2.0], "rms")
    with pytest.raises(ValueError, match="unknown amplitude definition"):
        peak_index([1.0, 2.0], "max")
    with pytest.raises(ValueError, match="empty window"):
        amplitude(np.zeros(0), "peak")


def _starts_at_the_step(jump=0.3, level=10.0, s=15.35, f=25.0, dt=1e-4, span=0.5):
    """A model trace that starts exactly at the step: x(0) = jump * L (no sample at the pre
    level 0), x(t) = L (1 - (1 - jump) exp(-s t) cos(w t)); it stays above 0."""
    t = np.arange(0.0, span, dt)
    return level * (1.0 - (1.0 - jump) * np.exp(-s * t) * np.cos(2 * math.pi * f * t))


def test_a_trace_that_starts_at_the_step_gets_the_measured_windows_amplitudes():
    """The same event through the one function, once as a model trace starting exactly at the
    step (first sample = the jump) and once as a measured window (which starts at its last
    sample before the onset, at the pre level): the three amplitudes agree. half_pp left the
    step out of the model trace (min = the jump, not the pre level): 3.69 N·m where the
    measured window gives 5.19 (29 % less)."""
    x = _starts_at_the_step()
    measured = np.concatenate(([0.0], x))  # the measured window: the pre sample first
    for d in ("peak", "overshoot", "half_pp"):
        a_model = amplitude(x, d, pre=0.0, post=10.0)
        a_measured = amplitude(measured, d, pre=0.0, post=10.0)
        assert a_model == pytest.approx(a_measured, rel=1e-12)
    # half_pp spans the pre level: (max x - 0) / 2, which the peak equals twice
    assert amplitude(x, "half_pp", pre=0.0) == pytest.approx(0.5 * x.max(), rel=1e-12)
    # without pre the window is what it is (the first sample is the only level known)
    assert amplitude(x, "half_pp") == pytest.approx(0.5 * (x.max() - x.min()), rel=1e-12)


def test_a_trace_that_never_settles():
    """An undamped 25 Hz oscillation about a level of 10 N·m from rest (1 - cos): peak 2L and
    half_pp L whatever the window; overshoot by its default post (the last sample) depends
    on where the window ends, by an explicit post it does not."""
    t = np.arange(0.0, 0.5, 1e-4)
    x = 10.0 * (1.0 - np.cos(2 * math.pi * 25.0 * t))
    for end in (len(t), len(t) - 99):  # to 0.4999 s, and to 0.49 s (a quarter period less)
        w = x[:end]
        assert amplitude(w, "peak", pre=0.0) == pytest.approx(20.0, rel=1e-4)
        assert amplitude(w, "half_pp", pre=0.0) == pytest.approx(10.0, rel=1e-4)
        assert amplitude(w, "overshoot", post=10.0) == pytest.approx(10.0, rel=1e-4)
    # the default post: the last sample, ~0 at 0.4999 s (a whole number of periods) and 10 at
    # 0.49 s (a quarter period less), so overshoot reads 20 and 10: pass post for such a trace
    assert amplitude(x, "overshoot") == pytest.approx(20.0, rel=1e-4)
    assert amplitude(x[:len(t) - 99], "overshoot") == pytest.approx(10.0, rel=1e-6)
