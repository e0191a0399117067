"""``babblelab fit``: caregiver models fitted to participants' choices, and checks of the fits.

    babblelab fit EXPORT_DIR [--models …] [--method mle|hierarchical] [--out DIR] [--json]
    babblelab fit recover --model NAME --participants N [--config STUDY] [--seed S] [--json]
    babblelab fit confusion --models … --participants N [--config STUDY] [--json]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from babblelab.errors import UserError

if TYPE_CHECKING:
    from babblelab.study.config import Study

DEFAULT_MODELS = "atp,associative,wsls,exclusion,random"
MODES = ("recover", "confusion")
METHODS = ("mle", "hierarchical")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "fit",
        help="fit caregiver models to participants' choices (MLE, BMS, hierarchical), recovery checks",
        description="Fit caregiver models to the choices in an export (babblelab export or simulate --out): "
                    "'babblelab fit EXPORT_DIR'. Check what a fit can tell: 'babblelab fit recover --model NAME "
                    "--participants N' (parameter recovery) and 'babblelab fit confusion --models A,B "
                    "--participants N' (model recovery). Methods: docs/fit.md.",
    )
    parser.add_argument("target", metavar="EXPORT_DIR|recover|confusion",
                        help="an export folder to fit, or 'recover' / 'confusion'")
    parser.add_argument("--models", help=f"comma-separated models to fit or compare (default: {DEFAULT_MODELS})")
    parser.add_argument("--model", help="recover: the model whose parameters are recovered")
    parser.add_argument("--options", default="",
                        help="options every model has to fit too, comma-separated: perseveration, lapse "
                             "(default: none; each model's own parameters only)")
    parser.add_argument("--method", choices=METHODS, default="mle",
                        help="maximum likelihood per participant (default) or a hierarchical Bayesian fit")
    parser.add_argument("--participants", type=int, help="recover/confusion: simulated participants (per model)")
    parser.add_argument("--config", metavar="STUDY.toml",
                        help="the study's config (default: the export's study.json, else the built-in demo "
                             "study; recover/confusion: the demo study)")
    parser.add_argument("--study", help="the study to fit when the export holds several")
    parser.add_argument("--include-pilot", action="store_true", help="fit pilot sessions too")
    parser.add_argument("--restarts", type=int, default=5, help="seeded optimiser restarts per participant (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="seed of restarts, draws and simulations (default 0)")
    parser.add_argument("--draws", type=int, default=1000, help="hierarchical: NUTS draws per chain (default 1000)")
    parser.add_argument("--warmup", type=int, default=500, help="hierarchical: NUTS warm-up steps per chain (default 500)")
    parser.add_argument("--chains", type=int, default=4, help="hierarchical: chains (default 4)")
    parser.add_argument("--max-tree-depth", type=int, default=6,
                        help="hierarchical: NUTS tree depth limit, at most 2^depth − 1 steps per draw (default 6)")
    parser.add_argument("--likelihood", choices=("auto", "grid", "replay"), default="auto",
                        help="hierarchical: integrate each participant's parameters out on a grid (models with one "
                             "or two parameters), or sample them with the replay's gradient; auto: grid when it "
                             "applies (default)")
    parser.add_argument("--out", metavar="DIR", help="write fit.json, tables, figures and fit_report.html here")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object")
    parser.set_defaults(handler=run)


def run(args) -> int:
    from babblelab.fit.likelihood import models as parse_models

    options = tuple(o.strip() for o in args.options.split(",") if o.strip())
    if args.restarts < 1:
        raise UserError("--restarts must be at least 1")
    if args.target in MODES:
        if args.participants is None or args.participants < 3:
            raise UserError(f"fit {args.target} needs --participants N (at least 3)")
        study = _study(args.config)
        if args.target == "recover":
            if not args.model:
                raise UserError("fit recover needs --model NAME")
            return _recover(args, parse_models([args.model], options)[0], study)
        return _confusion(args, parse_models(DEFAULT_MODELS if args.models is None else args.models, options), study)
    chosen = parse_models(DEFAULT_MODELS if args.models is None else args.models, options)
    if args.method == "hierarchical":
        return _hierarchical(args, chosen)
    return _fit(args, chosen)


def _study(config: str | None):
    from babblelab.study import default_study, load_study

    return load_study(config) if config else default_study()


def _choices(args):
    from babblelab.fit.data import choices_from_export

    if not Path(args.target).is_dir():
        raise UserError(f"export folder not found: {args.target} (or use 'fit recover' / 'fit confusion')")
    return choices_from_export(args.target, study_slug=args.study, config=args.config,
                               include_pilot=args.include_pilot)


def _fit(args, chosen) -> int:
    from babblelab.fit.recovery import predictive_check
    from babblelab.fit.report import fit_study, plain, write_outputs

    choices = _choices(args)
    document, fits = fit_study(chosen, choices, restarts=args.restarts, seed=args.seed, source=args.target)
    if args.out:
        best = min(fits, key=lambda name: fits[name].bic.sum())
        curves = predictive_check(fits[best].model, fits[best].params, choices, seed=args.seed)
        document["predictive_check"] = {"model": best, "replicates": 20, "curves": curves}
        write_outputs(document, fits, choices, Path(args.out), document["predictive_check"])
    if args.json:
        print(json.dumps(plain(document)))
    else:
        _print_fit(document, args.out)
    return 0


def _print_fit(document: dict, out) -> None:
    label = "SIMULATED " if document["simulated"] else ""
    print(f"{label}study {document['study']}: {document['participants']} participants, "
          f"{document['trials']['total']} choices; maximum likelihood, {document['restarts']} restarts")
    bms = document["bms"]
    for name, block in sorted(document["models"].items(), key=lambda item: item[1]["sum_bic"]):
        print(f"  {name:>16}: k={block['k']}, sum BIC {block['sum_bic']:.1f}, best for "
              f"{document['best_counts'][name]}, PXP {bms['protected_exceedance'][name]:.3f}")
    for note in document["notes"]:
        print(f"  note: {note}")
    if out:
        print(f"  wrote {out}/fit.json, tables/, figures/, fit_report.html, population_*.json")


def _hierarchical(args, chosen) -> int:
    from babblelab.fit.hierarchical import Sampler, fit_hierarchical
    from babblelab.fit.marginal import MAX_GRID_PARAMETERS
    from babblelab.fit.report import plain

    try:
        import arviz_stats  # noqa: F401
        import numpyro  # noqa: F401
    except ImportError:
        raise UserError("--method hierarchical needs NumPyro, JAX and ArviZ: pip install 'babblelab[hierarchical]'") from None
    if args.draws < 10 or args.warmup < 10 or args.chains < 1:
        raise UserError("--draws and --warmup must be at least 10 and --chains at least 1")
    if args.max_tree_depth < 1:  # 0 and below ended inside NumPyro in an IndexError or a JAX TypeError
        raise UserError(f"--max-tree-depth must be at least 1, got {args.max_tree_depth}")
    choices = _choices(args)
    sampler = Sampler(draws=args.draws, warmup=args.warmup, chains=args.chains, max_tree_depth=args.max_tree_depth,
                      likelihood=args.likelihood)
    too_many = [m.label for m in chosen if args.likelihood == "grid" and m.k > MAX_GRID_PARAMETERS]
    if too_many:
        raise UserError(f"--likelihood grid integrates at most {MAX_GRID_PARAMETERS} parameters per participant; "
                        f"{', '.join(too_many)} ha{'s' if len(too_many) == 1 else 've'} more: use --likelihood replay or auto")
    document = fit_hierarchical(chosen, choices, sampler=sampler, seed=args.seed, source=args.target,
                                out=Path(args.out) if args.out else None)
    if args.json:
        print(json.dumps(plain(document)))
    else:
        print(f"{'SIMULATED ' if document['simulated'] else ''}study {document['study']}: {document['participants']} "
              f"participants; hierarchical Bayesian fit, {document['chains']} chains × ({document['warmup']} warm-up + "
              f"{document['draws']} draws)")
        for name, block in document["models"].items():
            checks = block["diagnostics"]
            sampled = "" if checks["max_rhat"] is None else (
                f", max R-hat {checks['max_rhat']:.3f}, min bulk ESS {checks['min_ess_bulk']:.0f}")
            elpd = "undefined" if block["loo"]["elpd"] is None else f"{block['loo']['elpd']:.1f} (se {block['loo']['se']:.1f})"
            print(f"  {name:>16}: elpd_loo {elpd}{sampled}"
                  f"{'' if checks['converged'] else '  NOT CONVERGED'}")
        for note in document["notes"]:
            print(f"  note: {note}")
        if args.out:
            print(f"  wrote {args.out}/fit_hierarchical.json, tables/, figures/, fit_hierarchical_report.html, "
                  "population_hierarchical_*.json")
    if not all(block["diagnostics"]["converged"] for block in document["models"].values()):
        print("babblelab: warning: a hierarchical fit did not converge (R-hat > 1.01 or ESS < 400); "
              "do not interpret it: run longer (--draws, --warmup)", file=sys.stderr)
        return 3
    return 0


def _recover(args, model, study: Study) -> int:
    from babblelab.fit.recovery import recover
    from babblelab.fit.report import plain

    result = recover(model, args.participants, study, seed=args.seed, restarts=args.restarts)
    if args.out:
        _scatter(result, Path(args.out))
    if args.json:
        print(json.dumps(plain({k: v for k, v in result.items() if k not in ("true", "fitted")})))
    else:
        print(f"SIMULATED parameter recovery, {result['model']}: {result['participants']} participants of study "
              f"{result['study']} ({result['trials_per_participant']['min']}–{result['trials_per_participant']['max']} "
              f"choices each); prior: {result['prior']}")
        for name, p in result["parameters"].items():
            r = "undefined" if p["r"] is None else f"{p['r']:.2f}"
            flag = "" if p["recoverable"] else "   NOT RECOVERABLE at this trial count"
            print(f"  {name:>24}: r {r}, bias {p['bias']:+.3f}, rmse {p['rmse']:.3f}{flag}")
    return 0


def _scatter(result: dict, out: Path) -> None:
    import matplotlib.pyplot as plt
    import numpy as np

    from babblelab import figures

    names = list(result["parameters"])
    true, fitted = np.array(result["true"]), np.array(result["fitted"])
    figure, axes = plt.subplots(1, len(names), figsize=(2.6 * len(names) + 0.4, 2.9), squeeze=False)
    for j, (axis, name) in enumerate(zip(axes[0], names)):
        p = result["parameters"][name]
        axis.scatter(true[:, j], fitted[:, j], s=6, alpha=0.5, color=figures.COLOURS[0])
        axis.plot([p["low"], p["high"]], [p["low"], p["high"]], color="grey", linewidth=1)
        r = "—" if p["r"] is None else f"{p['r']:.2f}"
        axis.set_title(f"{name} (r = {r})", fontsize=8)
        axis.set_xlabel("true", fontsize=8)
    axes[0][0].set_ylabel("fitted")
    figure.suptitle(f"Parameter recovery: {result['model']}, {result['participants']} participants", fontsize=9)
    figures.mark_simulated(figure, True)
    figures.save(figure, out / f"recovery_{result['model']}")
    (out / f"recovery_{result['model']}.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")


def _confusion(args, chosen, study: Study) -> int:
    from babblelab.fit.recovery import confusion
    from babblelab.fit.report import plain

    restarts = min(args.restarts, 3)
    result = confusion(chosen, args.participants, study, seed=args.seed, restarts=restarts)
    if args.out:
        _confusion_outputs(result, Path(args.out))
    if args.json:
        print(json.dumps(plain(result)))
    else:
        names = result["models"]
        print(f"SIMULATED model recovery: {result['participants']} participants per generating model, study "
              f"{result['study']}; rows generate, columns win by BIC (accuracy {result['accuracy']:.2f})")
        print("  " + " " * 16 + "".join(f"{n:>14}" for n in names))
        for name, row in zip(names, result["fractions"]):
            print(f"  {name:>16}" + "".join(f"{v:>14.2f}" for v in row))
    return 0


def _confusion_outputs(result: dict, out: Path) -> None:
    import matplotlib.pyplot as plt

    from babblelab import figures
    from babblelab.analysis.report import write_csv

    names = result["models"]
    write_csv(out / "confusion.csv", ["generating", *names],
              [[n, *row] for n, row in zip(names, result["counts"])])
    figure, axis = plt.subplots(figsize=(1.2 * len(names) + 2, 1.0 * len(names) + 1.5))
    axis.imshow(result["fractions"], vmin=0, vmax=1, cmap="Blues")
    for i, row in enumerate(result["fractions"]):
        for j, value in enumerate(row):
            axis.text(j, i, f"{value:.2f}", ha="center", va="center", color="white" if value > 0.6 else "black")
    axis.set_xticks(range(len(names)), names, rotation=30, fontsize=8)
    axis.set_yticks(range(len(names)), names, fontsize=8)
    axis.set_xlabel("winning model (lowest BIC)")
    axis.set_ylabel("generating model")
    axis.set_title("Model recovery (confusion matrix)", fontsize=9)
    figures.mark_simulated(figure, True)
    figures.save(figure, out / "confusion")
    (out / "confusion.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
