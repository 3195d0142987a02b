"""Why the main job's verdict on the bundled example campaign is what it is; writes the tables
into docs/report.md (between the ``<!-- example-verdict:... -->`` markers).

Three questions, each answered by running the toolkit:

1. The verdict on ``data/bench/paper-20`` as ``clutchbench report`` gives it (the Monte Carlo
   draws phi_r only), and with the simulated bench's own parameter spreads stated
   (``uncertain=``; ``toolkit.synth.DEFAULT_SPREADS`` mapped onto the Monte Carlo's names),
   with the p-value of every required criterion; and with phi_r only at twice the Monte Carlo
   size (``--n-mc-more``): an order-statistic p-value from m samples is at least 2n/(m + n), so
   a measured extreme beyond every sample shows no more than that bound, which more samples lower.
2. Whether the campaign's own random draws look like their distribution: the 20 ratchet-pawl
   angles phi_r / phi_rmax of the manifest against Uniform(0, 1) (Eq. (18)), by the same
   Cramer-von Mises and Kolmogorov-Smirnov tests (``scipy.stats``).
3. The size of the verdict: how often the default criteria, and the family-wise ones
   (``data/criteria/familywise.toml``: Holm across the p-value criteria), REJECT n = 20
   amplitudes drawn from the model itself (independent iid draws, so the model is exactly
   right), over ``--replicates`` campaigns, against predictions of several seeds
   (``--prediction-seeds``), drawn as the report draws them (stratified) and iid (the top of
   2,000 iid draws is sparse, so the maximum's p-value moves with their luck). Several required
   criteria at 5 % each reject a right model more often than 5 % in all.

    /work/venv/bin/python scripts/example_verdict.py               # written (~21 min, idle 2 cores)
    /work/venv/bin/python scripts/example_verdict.py --print       # print, do not write
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import platform
import re
import sys
from pathlib import Path

import numpy as np
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "report.md"
MARKER = "example-verdict"

from toolkit import engagement  # noqa: E402
from toolkit.criteria import evaluate, load_criteria  # noqa: E402
from toolkit.report import build_report  # noqa: E402
from toolkit.resources import bundled  # noqa: E402
from toolkit.synth import DEFAULT_SPREADS  # noqa: E402
from toolkit.validation import criteria_metrics, validate  # noqa: E402

#: toolkit.synth's spread keys -> the Monte Carlo's parameter names. The bench draws each shaft
#: line's damping ratio apart; the Monte Carlo has one ``zeta`` for both (the nearest statement).
#: The meter-section stiffness (3 %) and rotor inertia (1 %) have no Monte Carlo name and are
#: left out: they move the peak far less than the rest (docs/example-data.md).
SPREAD_NAMES = {"clutch.c": "c", "clutch.f_h": "f_h", "clutch.f_p": "f_p", "clutch.f_g": "f_g",
                "driving.damping.zeta": "zeta"}


def bench_spreads() -> dict[str, str]:
    """The simulated bench's spreads as ``uncertain=`` (synth: value = nominal * exp(N(0, sd)))."""
    return {SPREAD_NAMES[s.key]: f"lognormal:{s.sd}" for s in DEFAULT_SPREADS
            if s.key in SPREAD_NAMES}


def verdict_rows(n_mc: int, seed: int, n_mc_more: int) -> list[dict]:
    """The verdict as the report gives it, with the bench's spreads stated, and with phi_r only
    at ``n_mc_more`` samples (the order-statistic p-values of m samples are >= 2n/(m + n): a
    measured extreme beyond every sample shows only that bound, and more samples lower it)."""
    rows = []
    for label, unc, m in (("phi_r only (the default)", None, n_mc),
                          ("phi_r and the bench's spreads", bench_spreads(), n_mc),
                          (f"phi_r only, {n_mc_more} samples", None, n_mc_more)):
        r = build_report(None, n_mc=m, seed=seed, figures=False, uncertain=unc,
                         progress=False, command="scripts/example_verdict.py").results
        like = r["conditions"][0]["like_with_like"]
        metrics = criteria_metrics(like)
        for criteria in ("default", "familywise"):
            res = evaluate(load_criteria(criteria), metrics)
            req = {o.id: o.to_dict() for o in res.outcomes if o.required}
            rows.append(_row(f"{label}, {criteria} criteria", unc, res.verdict, req, like))
    return rows


def _row(label, unc, verdict, req, like) -> dict:
    return {"label": label, "uncertain": unc or {}, "verdict": verdict, "required": req,
            "n_mc": like["predicted"]["n"],
            "measured_mean": like["measured"]["mean"], "predicted_mean": like["predicted"]["mean"],
            "measured_max": like["measured"]["max"], "predicted_max": like["predicted"]["max"]}


def model_band() -> tuple[float, float]:
    """The torque-meter amplitude's range over phi_r (the model with no parameter spread)."""
    bp = engagement.load_bench_params(None)
    return tuple(float(v) for v in engagement.band(bp, n=100).range(bp.compare["torque_meter"]))


def draw_check() -> dict:
    path = Path(bundled("bench", "paper-20", "manifest.json"))
    man = json.loads(path.read_text(encoding="utf-8"))
    u = np.array([e["phi_r"] / e["phi_r_max"] for e in man["engagements"]])
    return {"n": int(u.size), "mean": float(u.mean()),
            "sd_of_mean": float(np.sqrt(1 / 12 / u.size)),
            "cvm_p": float(stats.cramervonmises(u, "uniform").pvalue),
            "ks_p": float(stats.kstest(u, "uniform").pvalue), "seed": man["seed"]}


def size_check(replicates: int, n: int, n_mc: int, seed: int, prediction_seeds,
               iid: bool = False) -> list[dict]:
    """Rejection rates of a right model, for each ``n_mc``-sample prediction (one per seed)
    against the same ``replicates`` campaigns of ``n`` trials drawn independently of them."""
    bp = engagement.load_bench_params(None)
    section = bp.compare["torque_meter"]
    # a bench campaign's trials are independent: iid draws, not the prediction's Latin hypercube
    truth = engagement.montecarlo(bp, n=replicates * n, seed=seed + 10_000, stratified=False,
                                  progress=False).samples[section].to_numpy()
    band = engagement.band(bp, n=100).range(section)
    crits = {name: load_criteria(name) for name in ("default", "familywise")}
    rows = []
    for pseed in prediction_seeds:
        predicted = engagement.montecarlo(bp, n=n_mc, seed=pseed, stratified=not iid,
                                          progress=False).samples[section].to_numpy()
        out = {name: {"rejects": 0, "inconclusive": 0, "failed": {}} for name in crits}
        for k in range(replicates):
            res = validate(truth[k * n:(k + 1) * n], predicted, criteria=crits["default"],
                           band=band, comparison="like_with_like", fs=1000.0, seed=seed + k,
                           power=False).metrics()
            for name, crit in crits.items():  # the same metrics (shared inputs), judged by each
                ev = evaluate(crit, res)
                out[name]["rejects"] += ev.verdict == "REJECT"
                out[name]["inconclusive"] += ev.verdict == "INCONCLUSIVE"  # unresolved passes
                for o in ev.outcomes:
                    if o.required and o.passed is False:
                        out[name]["failed"][o.id] = out[name]["failed"].get(o.id, 0) + 1
        for v in out.values():
            ci = stats.binomtest(v["rejects"], replicates).proportion_ci(0.95, method="exact")
            v.update(rate=v["rejects"] / replicates, ci=(ci.low, ci.high))
        rows.append({"prediction_seed": pseed, "draws": "iid" if iid else "stratified",
                     "replicates": replicates, "n": n, "n_mc": n_mc,
                     "by_criteria": out})
    return rows


def render(rows, draws, size, band) -> str:
    ids = list(rows[0]["required"])
    out = ["| Monte Carlo draws, criteria | verdict | measured mean / max (N·m) | "
           "predicted mean / max (N·m) | "
           + " | ".join(f"{i} p" if "bound" not in i and "coverage" not in i else i for i in ids)
           + " |", "|---|---|---|---|" + "---|" * len(ids)]
    for r in rows:
        cells = []
        for i in ids:
            o = r["required"][i]
            adj = "" if o.get("adjusted") is None else f", adjusted {o['adjusted']:.3g}"
            value = "-" if o["value"] is None else f"{o['value']:.3g}"
            state = o["state"]
            cells.append(f"{value}{adj} ({state})")
        out.append(f"| {r['label']} | {r['verdict']} | {r['measured_mean']:.1f} / "
                   f"{r['measured_max']:.1f} | {r['predicted_mean']:.1f} / {r['predicted_max']:.1f}"
                   f" | " + " | ".join(cells) + " |")
    spreads = ", ".join(f"{k} {v}" for k, v in next(r for r in rows if r["uncertain"])
                        ["uncertain"].items())
    out += ["", "Spreads stated in the rows 'phi_r and the bench's spreads' (`--uncertain`): "
            f"{spreads}. Monte Carlo size {rows[0]['n_mc']} (the report's default) unless the row "
            f"says otherwise. The model's band at the torque meter with phi_r only (its lowest and "
            f"highest amplitude, `engagement.band`): [{band[0]:.2f}, {band[1]:.2f}] N·m.", "",
            f"The campaign's own {draws['n']} draws of phi_r / phi_rmax (manifest, seed "
            f"{draws['seed']}): mean {draws['mean']:.3f} "
            f"(expected 0.5 ± {draws['sd_of_mean']:.3f}); "
            f"against Uniform(0, 1) Cramer-von Mises p = {draws['cvm_p']:.3f}, "
            f"Kolmogorov-Smirnov p = {draws['ks_p']:.3f}.", "",
            f"Size of the verdict: how often a right model is rejected. {size[0]['replicates']} "
            f"campaigns of n = {size[0]['n']} amplitudes drawn from the model itself (phi_r "
            f"only), judged against {size[0]['n_mc']}-sample predictions of independent seeds "
            "(the report's default size; seed 0 is the report's own):", "",
            "| prediction seed | prediction draws | criteria | REJECT | "
            "rate (exact 95 % interval) | failing criteria (campaigns) | INCONCLUSIVE |",
            "|---|---|---|---|---|---|---|"]
    for row in size:
        for name, v in row["by_criteria"].items():
            failing = ", ".join(f"{k} {c}" for k, c in sorted(v["failed"].items())) or "none"
            out.append(f"| {row['prediction_seed']} | {row['draws']} | {name} | {v['rejects']} / "
                       f"{row['replicates']} | {100 * v['rate']:.1f} % ({100 * v['ci'][0]:.1f}-"
                       f"{100 * v['ci'][1]:.1f} %) | {failing} | {v['inconclusive']} |")
    out += ["", f"_Generated by `python scripts/example_verdict.py` on "
            f"{dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC ({platform.machine()}, Python "
            f"{platform.python_version()})._"]
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n-mc", type=int, default=2000,
                    help="Monte Carlo size (the report's default)")
    ap.add_argument("--n-mc-more", type=int, default=4000,
                    help="Monte Carlo size of the extra phi_r-only rows")
    ap.add_argument("--replicates", type=int, default=200, help="campaigns of the size check")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--prediction-seeds", type=int, nargs="+", default=[0, 1, 2],
                    help="seeds of the predictions the size check judges against")
    ap.add_argument("--print", action="store_true", help="print, do not write docs/report.md")
    a = ap.parse_args(argv)
    body = render(verdict_rows(a.n_mc, a.seed, a.n_mc_more), draw_check(),
                  size_check(a.replicates, 20, a.n_mc, a.seed, a.prediction_seeds)
                  + size_check(a.replicates, 20, a.n_mc, a.seed, a.prediction_seeds, iid=True),
                  model_band())
    if a.print:
        sys.stdout.write(body)
        return 0
    text = DOC.read_text(encoding="utf-8")
    pattern = re.compile(rf"(<!-- {MARKER}:start -->\n).*?(<!-- {MARKER}:end -->)", re.S)
    if not pattern.search(text):
        raise SystemExit(f"{DOC}: no <!-- {MARKER}:start/end --> markers")
    DOC.write_text(pattern.sub(lambda m: m.group(1) + body + m.group(2), text), encoding="utf-8")
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
