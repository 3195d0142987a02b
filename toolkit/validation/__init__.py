"""Validation of the engagement model against measured trials: metrics and verdicts.

One module per idea:

- :mod:`~toolkit.validation.paper`: the paper's deviations, recomputed (with sign, both readings);
- :mod:`~toolkit.validation.orderstats`: distributions of the minimum and maximum of n trials;
- :mod:`~toolkit.validation.areametric`: area validation metric and modified area metric;
- :mod:`~toolkit.validation.vv20`: ASME V&V 20 comparison error, validation uncertainty, peak
  under-read of sampling;
- :mod:`~toolkit.validation.twosample`: KS / CvM / AD tests, band coverage, bootstrap;
- :mod:`~toolkit.validation.power`: power and sample size;
- :mod:`~toolkit.validation.campaign`: amplitude vs engaging torque, u-pooling;
- :mod:`~toolkit.validation.assessment`: :func:`validate`, :func:`validate_campaign`.

Acceptance criteria live in :mod:`toolkit.criteria`. Formulas and references: docs/validation.md.
"""

from toolkit.validation.areametric import (AreaMetric, ModifiedArea, area_metric, area_reference,
                                           area_validation, modified_area)
from toolkit.validation.assessment import (CampaignValidation, ValidationResult,
                                           criteria_metrics, measurement_uncertainty, validate,
                                           validate_campaign)
from toolkit.validation.campaign import TorqueTrend, UPooling, torque_trend, u_pooling, u_values
from toolkit.validation.orderstats import (ExtremeDistribution, OrderStatistics, extreme_cdf,
                                           extremes, order_statistic)
from toolkit.validation.paper import (Deviation, ExtremeDeviations, PaperDeviations, deviation,
                                      extreme_deviations, load_reported, paper_deviations)
from toolkit.validation.power import Alternative, PowerResult, power_analysis, power_at
from toolkit.validation.twosample import (BandFraction, BootstrapInterval, TwoSampleTests,
                                          band_fraction, bootstrap_intervals, two_sample_tests,
                                          wilks_confidence)
from toolkit.validation.vv20 import (VV20, MeasurementUncertainty, PeakUnderread, peak_underread,
                                     peak_underread_closed_form, vv20)

__all__ = [
    "AreaMetric", "ModifiedArea", "area_metric", "area_reference", "area_validation",
    "modified_area", "CampaignValidation", "ValidationResult", "criteria_metrics",
    "measurement_uncertainty",
    "validate", "validate_campaign", "TorqueTrend", "UPooling", "torque_trend", "u_pooling",
    "u_values", "ExtremeDistribution", "OrderStatistics", "extreme_cdf", "extremes",
    "order_statistic", "Deviation", "ExtremeDeviations", "PaperDeviations", "deviation",
    "extreme_deviations", "load_reported", "paper_deviations", "Alternative", "PowerResult",
    "power_analysis", "power_at", "BandFraction", "BootstrapInterval", "TwoSampleTests",
    "band_fraction", "bootstrap_intervals", "two_sample_tests", "wilks_confidence", "VV20",
    "MeasurementUncertainty", "PeakUnderread", "peak_underread", "peak_underread_closed_form",
    "vv20"
]
