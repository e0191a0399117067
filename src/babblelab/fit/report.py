"""`babblelab fit` results: the JSON document, CSV tables, figures, the HTML section and the
caregiver-population file that ``babblelab simulate --caregiver-population`` reads."""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np

from babblelab import figures
from babblelab.analysis.report import STYLE, caption, fmt, image, table, write_csv
from babblelab.analysis.report.formats import p_text
from babblelab.errors import UserError
from babblelab.fit.compare import condition_effects, control_effects, model_comparison
from babblelab.fit.data import Choices
from babblelab.fit.likelihood import Model
from babblelab.fit.mle import MLEFit, fit_mle
from babblelab.tables.metrics import FEEDBACK_LABELS as LABELS

SCHEMA = "babblelab.fit/1"
POPULATION_SCHEMA = "babblelab.caregiver-population/1"


def fit_study(models: list[Model], choices: Choices, *, restarts: int = 5, seed: int = 0,
              source: str = "", n_resamples: int = 2000) -> tuple[dict, dict[str, MLEFit]]:
    """Fit every model by maximum likelihood and compare them; (result document, fits)."""
    fits = {m.label: fit_mle(m, choices, restarts=restarts, seed=seed) for m in models}
    comparison = model_comparison(fits)
    document = {
        "schema": SCHEMA, "method": "mle", "source": source, "study": choices.study.slug,
        "simulated": bool(choices.simulated), "participants": choices.n_participants,
        "sessions": choices.n_sessions, "trials": _trial_counts(choices), "restarts": restarts, "seed": seed,
        "models": {name: _model_block(fit) for name, fit in fits.items()},
        **comparison,
        "condition_effects": {name: condition_effects(fit, seed=seed, n_resamples=n_resamples)
                              for name, fit in fits.items() if fit.model.k},
        **_control_block(fits, seed, n_resamples),
        "notes": _notes(choices, fits),
    }
    return document, fits


def _control_block(fits: dict[str, MLEFit], seed: int, n_resamples: int) -> dict:
    """``condition_effects_vs_common`` {MODEL: {CONTRAST: {PARAMETER: ..}}}, only with a common-outcome control."""
    block = {name: effects for name, fit in fits.items() if fit.model.k
             for effects in [control_effects(fit, seed=seed, n_resamples=n_resamples)] if effects}
    return {"condition_effects_vs_common": block} if block else {}


def _effect_tables(document: dict):
    """(model, contrast, parameter, tests) of every parameter comparison between feedback groups."""
    for name, block in document["condition_effects"].items():
        for parameter, tests in block.items():
            yield name, "dot_vs_nondot", parameter, tests
    for name, contrasts in document.get("condition_effects_vs_common", {}).items():
        for contrast, block in contrasts.items():
            for parameter, tests in block.items():
                yield name, contrast, parameter, tests


def _trial_counts(choices: Choices) -> dict:
    per = choices.trials_per_participant()
    return {"total": int(per.sum()), "per_participant_min": int(per.min()), "per_participant_max": int(per.max())}


def _model_block(fit: MLEFit) -> dict:
    return {
        "parameters": list(fit.model.names),
        "bounds": {p.name: [p.low, p.high] for p in fit.model.parameters},
        "k": fit.model.k,
        "per_participant": fit.participant_rows(),
        "sum_loglik": float(fit.loglik.sum()), "sum_aic": float(fit.aic.sum()), "sum_bic": float(fit.bic.sum()),
        "optimiser": fit.optimiser,
    }


def _notes(choices: Choices, fits: dict[str, MLEFit]) -> list[str]:
    notes = list(choices.notes)
    if choices.simulated:
        notes.append("SIMULATED data: these participants are model caregivers, not people")
    for name, fit in fits.items():
        lonely = int((fit.restarts_agreeing < 2).sum()) if fit.restarts > 1 and fit.model.k else 0
        if lonely:
            notes.append(f"{name}: for {lonely} participant(s) only one restart reached the best log-likelihood "
                         "(the likelihood has several optima; more restarts may find a better one)")
        undefined = sum(1 for note in fit.se_notes if note)
        if undefined and fit.model.k:
            notes.append(f"{name}: standard errors are undefined for {undefined} of {len(fit.se_notes)} participants "
                         "(a parameter on its bound or not identified; see se_note per participant)")
    per = choices.trials_per_participant()
    if per.max() < 30:
        notes.append(f"participants made {per.min()}–{per.max()} choices: with so few trials most parameters are "
                     "weakly identified; check `babblelab fit recover` for this study before reading them")
    return notes


def plain(value):
    """JSON-safe: NaN and infinities become null, numpy scalars become numbers."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def population(fit: MLEFit, source: str) -> dict:
    """The fitted group distribution of one model, for ``simulate --caregiver-population``: per
    parameter the mean and SD of the participants' estimates on the parameter's logit scale
    (``Parameter.to_unbounded``), their correlations there, and the estimates themselves."""
    parameters = fit.model.parameters
    z = np.column_stack([p.to_unbounded(fit.params[:, j]) for j, p in enumerate(parameters)])
    correlation = np.corrcoef(z, rowvar=False) if len(z) > 2 and fit.model.k > 1 else np.eye(fit.model.k)
    return plain({
        "schema": POPULATION_SCHEMA, "model": fit.model.name, "method": "mle", "source": source,
        "participants": len(fit.participants),
        "parameters": {p.name: {"low": p.low, "high": p.high, "scale": "logit",
                                "mean": float(z[:, j].mean()), "sd": float(z[:, j].std(ddof=1)) if len(z) > 1 else 0.0}
                       for j, p in enumerate(parameters)},
        "correlation": np.nan_to_num(correlation).tolist(),
        "estimates": [{p.name: float(fit.params[i, j]) for j, p in enumerate(parameters)} for i in range(len(z))],
    })


def write_outputs(document: dict, fits: dict[str, MLEFit], choices: Choices, out: Path,
                  predictive: dict | None = None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "fit.json").write_text(json.dumps(plain(document), indent=2) + "\n", encoding="utf-8")
    for name, fit in fits.items():
        if fit.model.k:
            (out / f"population_{name}.json").write_text(
                json.dumps(population(fit, document["source"]), indent=2) + "\n", encoding="utf-8")
    _write_tables(document, out / "tables")
    paths = _draw(document, fits, out / "figures", predictive)
    (out / "fit_report.html").write_text(render_page(document, paths), encoding="utf-8")


def _write_tables(document: dict, folder: Path) -> None:
    rows = []
    for name, block in document["models"].items():
        for row in block["per_participant"]:
            params = "; ".join(f"{k}={v:.4g}" for k, v in row["params"].items())
            ses = "; ".join(f"{k}={'' if v is None else f'{v:.4g}'}" for k, v in row["se"].items())
            rows.append([name, row["participant"], row["condition"], row["n_trials"], row["loglik"], row["aic"],
                         row["bic"], params, ses, row["se_note"], row["restarts_agreeing"],
                         document["best_by_bic"][row["participant"]] == name])
    write_csv(folder / "fit_participants.csv", ["model", "participant", "condition", "n_trials", "loglik", "aic",
                                                 "bic", "params", "se", "se_note", "restarts_agreeing", "best_by_bic"],
              rows)
    bms = document["bms"]
    write_csv(folder / "fit_models.csv",
              ["model", "k", "sum_loglik", "sum_aic", "sum_bic", "best_by_bic_count", "bms_frequency",
               "exceedance", "protected_exceedance"],
              [[n, b["k"], b["sum_loglik"], b["sum_aic"], b["sum_bic"], document["best_counts"][n],
                bms["frequencies"][n], bms["exceedance"][n], bms["protected_exceedance"][n]]
               for n, b in document["models"].items()])
    effects = []
    for name, contrast, parameter, tests in _effect_tables(document):
        means = [tests["descriptives"].get(group, {}).get("mean") for group in ("dot", "nondot", "common")]
        for test in ("welch_t", "mann_whitney"):
            t = tests[test]
            effects.append([name, contrast, parameter, test, t["statistic"], t["p_value"], t["effect_size"],
                            t["effect_size_name"], t["ci95"][0], t["ci95"][1], *means, " | ".join(t["warnings"])])
    write_csv(folder / "fit_condition_effects.csv",
              ["model", "contrast", "parameter", "test", "statistic", "p", "effect_size", "effect_size_name",
               "ci95_low", "ci95_high", "mean_dot", "mean_nondot", "mean_common", "warnings"], effects)


def _draw(document: dict, fits: dict[str, MLEFit], folder: Path, predictive: dict | None) -> dict:
    import matplotlib.pyplot as plt

    simulated = document["simulated"]
    paths = {"evidence": _evidence_figure(document, folder / "fit_evidence", simulated)}
    for name, fit in fits.items():
        if not fit.model.k:
            continue
        k = fit.model.k
        figure, axes = plt.subplots(1, k, figsize=(2.4 * k + 0.5, 3.2), squeeze=False)
        conditions = list(dict.fromkeys(fit.conditions))
        for j, axis in enumerate(axes[0]):
            for c, condition in enumerate(conditions):
                values = fit.params[np.array(fit.conditions) == condition, j]
                jitter = np.random.default_rng(j * 31 + c).uniform(-0.15, 0.15, len(values))
                axis.scatter(c + jitter, values, s=8, alpha=0.6, color=figures.COLOURS[c % len(figures.COLOURS)])
                if len(values):
                    axis.hlines(np.median(values), c - 0.3, c + 0.3, color="black")
            axis.set_xticks(range(len(conditions)), conditions, fontsize=8)
            axis.set_ylim(fit.model.low[j], fit.model.high[j])
            axis.set_title(fit.model.names[j], fontsize=9)
        figure.suptitle(f"{name}: fitted parameters per condition (line: median)", fontsize=10)
        figures.mark_simulated(figure, simulated)
        paths[f"params_{name}"] = figures.save(figure, folder / f"fit_params_{name}")
    if predictive:
        paths["predictive"] = _predictive_figure(predictive, folder / "fit_predictive", simulated)
    return paths


def _evidence_figure(document: dict, stem: Path, simulated: bool):
    import matplotlib.pyplot as plt

    names = list(document["models"])
    bic = np.array([document["models"][n]["sum_bic"] for n in names])
    pxp = [document["bms"]["protected_exceedance"][n] for n in names]
    figure, (left, right) = plt.subplots(1, 2, figsize=(9, 3.4))
    left.bar(names, bic - bic.min(), color=figures.COLOURS[0])
    left.set_ylabel("summed BIC − best (lower is better)")
    right.bar(names, pxp, color=figures.COLOURS[1])
    right.set_ylim(0, 1)
    right.set_ylabel("protected exceedance probability")
    for axis in (left, right):
        axis.tick_params(axis="x", labelrotation=30, labelsize=8)
    figure.suptitle("Model evidence", fontsize=10)
    figures.mark_simulated(figure, simulated)
    return figures.save(figure, stem)


def _predictive_figure(predictive: dict, stem: Path, simulated: bool):
    import matplotlib.pyplot as plt

    model = predictive["model"]
    figure, axis = plt.subplots(figsize=(7, 3.8))
    for c, (condition, curves) in enumerate(predictive["curves"].items()):
        colour = figures.COLOURS[c % len(figures.COLOURS)]
        axis.plot(curves["observed"]["iteration"], curves["observed"]["mean"], color=colour, marker="o",
                  markersize=3, label=f"{condition} observed")
        axis.plot(curves["predicted"]["iteration"], curves["predicted"]["mean"], color=colour, linestyle="--",
                  label=f"{condition} predicted ({model})")
    axis.set_xlabel("iteration")
    axis.set_ylabel("mean MAR")
    axis.set_ylim(-1.05, 1.05)
    axis.legend(fontsize=8)
    axis.set_title(f"Fitted predictive check: {model} simulated from each participant's fitted parameters",
                   fontsize=9)
    figures.mark_simulated(figure, simulated)
    return figures.save(figure, stem)


def render_section(document: dict, paths: dict) -> str:
    """The fit's section of an HTML report (no page chrome)."""
    names = list(document["models"])
    bms = document["bms"]
    parts = ['<section id="model-fits"><h2>Caregiver models fitted to the participants\' choices</h2>',
             f"<p>{document['participants']} participants, {document['trials']['total']} choices, maximum "
             f"likelihood with {document['restarts']} seeded restarts (seed {document['seed']}). Log evidence "
             f"for Bayesian model selection: −BIC/2; Bayesian omnibus risk {fmt(bms['bor'], 3)}.</p>",
             table(["model", "k", "Σ loglik", "Σ BIC", "best for", "frequency", "XP", "PXP"],
                   [[n, str(document["models"][n]["k"]), fmt(document["models"][n]["sum_loglik"], 1),
                     fmt(document["models"][n]["sum_bic"], 1), str(document["best_counts"][n]),
                     fmt(bms["frequencies"][n], 3), fmt(bms["exceedance"][n], 3),
                     fmt(bms["protected_exceedance"][n], 3)] for n in names]),
             *_figure(document, paths, "evidence", "model evidence",
                      "Model evidence: summed BIC above the best model (left) and protected exceedance probability "
                      "of random-effects Bayesian model selection (right).")]
    for name, block in document["condition_effects"].items():
        if not block:
            continue
        parts.append(f"<h3>{html.escape(name)}: parameters, DOT vs non-DOT</h3>")
        parts.append(_effects_table(block, ("dot", "nondot")))
        for contrast, control in document.get("condition_effects_vs_common", {}).get(name, {}).items():
            if control:
                pair = tuple(contrast.split("_vs_"))
                parts += [f"<h4>{html.escape(name)}: parameters, {html.escape(' vs '.join(LABELS[g] for g in pair))}</h4>",
                          _effects_table(control, pair)]
        parts += _figure(document, paths, f"params_{name}", f"{name} fitted parameters per condition",
                         f"{name}: each participant's fitted parameters per condition; line: the median.")
    if "predictive" in paths:
        parts += ["<h3>Fitted predictive check</h3>",
                  *_figure(document, paths, "predictive", "predicted vs observed MAR",
                           "Mean MAR per condition, observed (solid) and simulated from each participant's fitted "
                           "parameters (dashed).")]
    parts += ["<h3>Notes</h3>", "<ul>", *(f"<li>{html.escape(n)}</li>" for n in document["notes"]), "</ul>",
              "<p>Methods: docs/fit.md.</p></section>"]
    return "\n".join(parts)


def _effects_table(block: dict, pair: tuple[str, str]) -> str:
    """One row per parameter: each group's mean, Hedges' g with its CI and both tests' p."""
    header = ["parameter", *(f"mean {LABELS[g]}" for g in pair), "Hedges' g [95% CI]", "Welch p",
              "rank-biserial r", "Mann–Whitney p"]
    return table(header, [[p, *(fmt(t["descriptives"][g]["mean"], 3) for g in pair),
                           f"{fmt(t['welch_t']['effect_size'])} [{fmt(t['welch_t']['ci95'][0])}, "
                           f"{fmt(t['welch_t']['ci95'][1])}]", p_text(t["welch_t"]["p_value"]),
                           fmt(t["mann_whitney"]["effect_size"]), p_text(t["mann_whitney"]["p_value"])]
                          for p, t in block.items()])


def _figure(document: dict, paths: dict, key: str, alt: str, text: str) -> list[str]:
    """A figure of the section with its caption (which says SIMULATED for simulated data), if drawn."""
    if key not in paths:
        return []
    return [image(paths[key][0], alt), caption(document, text)]


FIGURE_STEMS = {"evidence": "fit_evidence", "predictive": "fit_predictive"}


def section_from_folder(folder: Path) -> tuple[dict, str]:
    """(fit.json, the fit's report section) from a ``babblelab fit --out`` folder, for ``analyze``."""
    document = read_fit(folder / "fit.json", "mle", "`babblelab fit EXPORT --out DIR`")
    stems = {**FIGURE_STEMS, **{f"params_{name}": f"fit_params_{name}" for name in document.get("models", {})}}
    return document, render_section(document, figures_present(folder, stems))


def read_fit(path: Path, method: str, written_by: str) -> dict:
    """A fit document of ``method`` from ``path``, or a one-line error saying how to write one."""
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise UserError(f"{path}: cannot read the fit ({error.__class__.__name__}); write it with {written_by}") from None
    if not isinstance(document, dict) or document.get("schema") != SCHEMA or document.get("method") != method:
        raise UserError(f"{path}: not a {method} fit written by {written_by} (schema {SCHEMA})")
    return document


def figures_present(folder: Path, stems: dict) -> dict:
    """{figure key: [its PNG]} of the figures ``stems`` names that the folder holds."""
    return {key: [folder / "figures" / f"{stem}.png"] for key, stem in stems.items()
            if (folder / "figures" / f"{stem}.png").is_file()}


def render_page(document: dict, paths: dict) -> str:
    return html_page(f"BabbleLab model fit: {document['study']}", document["simulated"],
                     render_section(document, paths))


def html_page(title: str, simulated: bool, section: str) -> str:
    """A stand-alone page around one report section, with the SIMULATED banner when it applies."""
    title += " (SIMULATED)" if simulated else ""
    banner = ('<p class="banner" role="alert">SIMULATED DATA: these participants are model caregivers, '
              "not people.</p>") if simulated else ""
    return "\n".join(["<!doctype html>", '<html lang="en"><head><meta charset="utf-8">',
                      f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>", banner,
                      f"<h1>{html.escape(title)}</h1>", section, "</body></html>"]) + "\n"
