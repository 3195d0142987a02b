"""``clutchbench report [RECORDINGS...]``: ingest, detect, simulate, validate, write the report.

Writes ``report.html`` (self-contained), ``results.json`` and ``report.md`` (with ``figures/``)
into ``--out`` (default ``reports/example/``). With no recordings it runs on the bundled example
campaign (``data/bench/paper-20``) and the bundled parameter set.

Overwriting: an existing report is never overwritten without ``--force``; the check runs before
any work. ``reports/example/`` is what the main job writes, so it is not tracked by git (a
committed copy would make the README's first command fail on a fresh clone, or overwrite a
tracked file).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from toolkit.cli.arguments import (add_reading_arguments, add_topic_options, intermix,
                                    reading_options, seed)
from toolkit.cli.output import print_json
from toolkit.errors import InputError
from toolkit.report_defaults import DEFAULT_N_MC, EXCLUDE_FLAGS


def add_campaign_arguments(p: argparse.ArgumentParser) -> None:
    """Options shared by ``report`` and ``validate``."""
    p.add_argument("recordings", nargs="*", metavar="RECORDING",
                   help="recording files or campaign directories (default: the bundled "
                        "20-trial example campaign)")
    p.add_argument("--params", metavar="FILE", help="bench parameter set (default "
                   "data/params/bench.toml)")
    p.add_argument("--criteria", metavar="FILE", help="acceptance criteria: a file, or a bundled "
                   "name: 'default' (data/criteria/default.toml, the default) or 'familywise' "
                   "(Holm across the p-value criteria)")
    p.add_argument("--n-mc", type=int, default=None, metavar="N",
                   help=f"Monte Carlo samples per engaging torque (default {DEFAULT_N_MC})")
    p.add_argument("--seed", type=seed, default=0, metavar="S",
                   help="seed of the Monte Carlo and every validation simulation (default 0)")
    p.add_argument("--m-in", type=float, metavar="N·m",
                   help="engaging torque of every event (default: manifest, header, bench file)")
    p.add_argument("--section", metavar="NAME",
                   help="model section measured by the torque meter (default [compare] "
                        "torque_meter of the bench file); with validate --predicted, the "
                        "column of the predicted file (a montecarlo --out file has one per "
                        "section)")
    p.add_argument("--paper-section", metavar="NAME",
                   help="section of the paper's own comparison (default [compare] driven_rotor)")
    p.add_argument("--definition", choices=("peak", "overshoot", "half_pp"),
                   help="amplitude definition (default the bench file's)")
    p.add_argument("--uncertain", action="append", default=[], metavar="NAME=DIST:SPREAD",
                   help="a parameter spread drawn per Monte Carlo trial beside φ_r, as for "
                        "`clutchbench montecarlo` (e.g. c=lognormal:0.1, zeta=lognormal:0.2); "
                        "repeat the option for each parameter (default: none, as in the paper)")
    add_reading_arguments(p)
    add_topic_options(p)
    p.add_argument("--keep-flagged", action="store_true",
                   help=f"keep events flagged {', '.join(EXCLUDE_FLAGS[:-1])} or "
                        f"{EXCLUDE_FLAGS[-1]} in the validation (default: left out and listed as "
                        "excluded)")


def build(args: argparse.Namespace, *, figures: bool):
    from toolkit.cli.montecarlo import parse_uncertain
    from toolkit.cli.simulate import naming_m_t
    from toolkit.report import build_report
    from toolkit.resources import bundled

    n_mc = DEFAULT_N_MC if args.n_mc is None else args.n_mc
    if n_mc < 10:
        raise InputError(f"--n-mc {n_mc}: needs at least 10 samples")
    # the working torque is the bench file's: a refusal of it names the file
    with naming_m_t(None, args.params or bundled("params", "bench.toml")):
        return build_report(
            args.recordings or None, params=args.params, criteria=args.criteria, n_mc=n_mc,
            seed=args.seed, m_in=args.m_in, section=args.section,
            paper_section=args.paper_section, definition=args.definition, figures=figures,
            exclude_flags=() if args.keep_flagged else EXCLUDE_FLAGS,
            uncertain=parse_uncertain(args.uncertain), read_options=reading_options(args),
            command=" ".join(shlex.quote(a) for a in ["clutchbench", *sys.argv[1:]]))


def print_torque_source(results: dict) -> None:
    """Where the engaging torque of the trials came from; said loudly when it is the bench
    file's default (no manifest or recording header stated it): a campaign at another torque
    would be validated at the wrong one, which nothing else on the terminal shows."""
    from toolkit.report_inputs import DEFAULT_TORQUE_SOURCE

    levels = ", ".join(f"{c['m_in']:g}" for c in results.get("conditions") or [])
    source = results.get("m_in_source") or ""
    sources = source.split(", ")  # engaging_torques joins its sources so
    line = f"engaging torque M_in = {levels} N·m, from {source}"
    if sources == [DEFAULT_TORQUE_SOURCE]:
        line += (" (no manifest.json or recording header states it: check that it is the "
                 "campaign's, or give --m-in)")
    elif DEFAULT_TORQUE_SOURCE in sources:
        line += (" (the bench file's for the trials whose manifest.json or recording header "
                 "does not state it: check that it is theirs, or give --m-in)")
    print(line)


def print_left_out(results: dict) -> None:
    """The events detected but left out of the validation, counted by reason (the report lists
    each; the terminal said only how many were used)."""
    from collections import Counter

    out = results.get("excluded_events") or []
    if out:
        counts = Counter(e["reason"] for e in out)
        print(f"left out: {len(out)} event(s), "
              + ", ".join(f"{n} {why}" for why, n in sorted(counts.items()))
              + " (listed in the report; --keep-flagged keeps the flagged ones)")


def print_unresolved(results: dict) -> None:
    """One line per required criterion the data did not decide (the verdict is then
    INCONCLUSIVE unless another fails): passed at its Monte Carlo floor, with the --n-mc that
    decides an order statistic's, or a bound whose interval reaches both sides of it."""
    for u in results.get("unresolved", []):
        where = f"{u['criterion']} ({u['section']}, M_in = {u['m_in']:g} N·m)"
        if u.get("by") == "uncertainty":
            print(f"unresolved: {where}: with {u['n']} trials its interval runs from "
                  f"{u['fail_value']:.3g} to {u['value']:.3g}, the bound {u['threshold']:g} "
                  "inside it; more trials decide it")
            continue
        need = (f"; --n-mc {u['n_mc_needed']} or more decides it" if u["n_mc_needed"] else
                "; a larger reference simulation would decide it")
        print(f"unresolved: {where} at --n-mc {u['n_mc']}{need}")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "report", help="validate a campaign against the model and write an HTML/JSON/Markdown report",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    add_campaign_arguments(p)
    p.add_argument("--out", metavar="DIR",
                   help="output directory (default reports/example)")
    p.add_argument("--force", action="store_true", help="overwrite an existing report in DIR")
    p.add_argument("--json", action="store_true", help="print results.json to stdout as well")
    intermix(p)  # recordings after options, as detect, info and convert take them
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from toolkit.report import DEFAULT_OUT, REPORT_FILES, check_out_dir, write_report

    force = args.force
    out = DEFAULT_OUT if args.out is None else Path(args.out)
    if not force:  # fail before the work, not after
        for name in REPORT_FILES.values():
            if (out / name).exists():
                raise FileExistsError(f"{out / name} exists (a report written before): pass "
                                      "--force to overwrite it, or --out DIR to write elsewhere")
    check_out_dir(out)
    report = build(args, figures=True)
    paths = write_report(report, out, force=force)
    if args.json:
        print_json(report.results)
    else:
        r = report.results
        if r["data"]["simulated"]:
            print("SIMULATED DATA: the trials are simulated, not measurements")
        print(f"verdict: {r['verdict']} ({r['verdict_basis']})")
        print(f"paper's comparison (rotor band vs torque meter): {r['paper_comparison_verdict']}")
        print_torque_source(r)
        for c in r["conditions"]:  # the verdict is over the assessed torques only
            if "skipped" in c:
                print(f"not assessed: M_in = {c['m_in']:g} N·m, {c['n']} trial(s) "
                      f"({c['skipped']})")
        if r["recordings_without_events"]:
            print(f"no engagement detected in: {', '.join(r['recordings_without_events'])}")
        print_left_out(r)
        print_unresolved(r)
        for c in (r["paper"]["maximum"], r["paper"]["minimum"]):
            state = "reproduces" if c["reproduces"] else "does NOT reproduce"
            print(f"paper {c['key']}: printed {c['printed']}%, recomputed "
                  f"{c['deviation']['relative_to_theory']:+.2f}% of theory / "
                  f"{c['deviation']['relative_to_measured']:+.2f}% of measurement: {state}")
        print(f"{r['n_events']} engagements, {r['timings']['total']:.1f} s")
        for k, p in paths.items():
            print(f"wrote {p}")
    return 0
