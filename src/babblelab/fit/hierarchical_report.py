"""What `babblelab fit --method hierarchical --out DIR` writes beside its JSON: CSV tables, figures
(parameter posteriors per condition, the LOO comparison) and the HTML section of the fit."""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from babblelab import figures
from babblelab.analysis.report import fmt, table, write_csv
from babblelab.fit.report import _figure, figures_present, html_page, read_fit

SECTION_ID = "hierarchical-fit"


def write_outputs(document: dict, out: Path) -> dict:
    """Tables, figures and fit_hierarchical_report.html from a ``fit_hierarchical`` document (names of
    their own, so a folder can hold a maximum-likelihood fit too); the figure paths."""
    write_tables(document, out / "tables")
    paths = draw(document, out / "figures")
    (out / "fit_hierarchical_report.html").write_text(render_page(document, paths), encoding="utf-8")
    return paths


def _sampled(document: dict):
    """(name, block) of the models that were sampled (a model without parameters has no posterior)."""
    return [(name, block) for name, block in document["models"].items() if block["parameters"]]


def write_tables(document: dict, folder: Path) -> None:
    group, participants, contrasts = [], [], []
    for name, block in _sampled(document):
        for parameter in block["parameters"]:
            for condition, summary in block["group"][parameter].items():
                group.append([name, parameter, "group_median", condition, summary["mean"], summary["median"],
                              *summary["ci95"]])
            spread = block["sigma_logit"][parameter]
            group.append([name, parameter, "sigma_logit", "", spread["mean"], spread["median"], *spread["ci95"]])
            if parameter in block["condition_contrasts"]:
                c = block["condition_contrasts"][parameter]
                contrasts.append([name, parameter, c["mean"], *c["ci95"], c["p_greater_than_zero"], c["dot_median"],
                                  c["nondot_median"]])
        for row in block["per_participant"]:
            for parameter in block["parameters"]:
                participants.append([name, row["participant"], row["condition"], parameter, row["params"][parameter],
                                     *row["ci95"][parameter]])
    write_csv(folder / "hierarchical_group.csv",
               ["model", "parameter", "quantity", "condition", "mean", "median", "ci95_low", "ci95_high"], group)
    write_csv(folder / "hierarchical_participants.csv",
               ["model", "participant", "condition", "parameter", "posterior_mean", "ci95_low", "ci95_high"],
               participants)
    write_csv(folder / "hierarchical_contrasts.csv",
               ["model", "parameter", "dot_minus_nondot_mean", "ci95_low", "ci95_high", "p_greater_than_zero",
                "dot_median", "nondot_median"], contrasts)
    write_csv(folder / "hierarchical_loo.csv",
               ["model", "kind", "elpd_loo", "se", "p_loo", "pareto_k_above_0_7", "rank", "elpd_diff", "dse",
                "max_rhat", "min_ess_bulk", "min_ess_tail", "converged", "divergences"], _loo_rows(document))


def _loo_rows(document: dict) -> list[list]:
    ranks = document.get("loo_compare", {})
    rows = []
    for name, block in document["models"].items():
        loo, checks, rank = block["loo"], block["diagnostics"], ranks.get(name, {})
        rows.append([name, loo.get("kind", "exact"), loo["elpd"], loo["se"], loo["p_loo"], loo["pareto_k_above_0_7"],
                     rank.get("rank"), rank.get("elpd_diff"), rank.get("dse"), checks["max_rhat"],
                     checks["min_ess_bulk"], checks["min_ess_tail"], checks["converged"], block.get("divergences", 0)])
    return rows


def draw(document: dict, folder: Path) -> dict:
    simulated = document["simulated"]
    paths = {}
    for name, block in _sampled(document):
        paths[f"params_{name}"] = _parameter_figure(name, block, folder / f"hierarchical_params_{name}", simulated)
    defined = [name for name, block in document["models"].items() if block["loo"]["elpd"] is not None]
    if defined:
        paths["loo"] = _loo_figure(document, defined, folder / "hierarchical_loo", simulated)
    return paths


def _parameter_figure(name: str, block: dict, stem: Path, simulated: bool):
    """Per parameter: each condition's group median (95 % interval) over its participants' posterior means."""
    import matplotlib.pyplot as plt

    parameters, conditions = block["parameters"], block["conditions"]
    figure, axes = plt.subplots(1, len(parameters), figsize=(2.6 * len(parameters) + 0.6, 3.3), squeeze=False)
    for j, (axis, parameter) in enumerate(zip(axes[0], parameters)):
        for c, condition in enumerate(conditions):
            colour = figures.COLOURS[c % len(figures.COLOURS)]
            means = [row["params"][parameter] for row in block["per_participant"] if row["condition"] == condition]
            jitter = np.random.default_rng(j * 31 + c).uniform(-0.18, 0.18, len(means))
            axis.scatter(c + jitter, means, s=7, alpha=0.45, color=colour)
            summary = block["group"][parameter][condition]
            axis.errorbar(c + 0.32, summary["median"], yerr=[[summary["median"] - summary["ci95"][0]],
                                                              [summary["ci95"][1] - summary["median"]]],
                          fmt="D", color="black", markersize=4, capsize=3)
        axis.set_xticks(range(len(conditions)), conditions, fontsize=8)
        axis.set_title(parameter, fontsize=9)
    figure.suptitle(f"{name}: group median per condition (◆, 95 % interval) and each participant's posterior mean",
                    fontsize=9)
    figures.mark_simulated(figure, simulated)
    return figures.save(figure, stem)


def _loo_figure(document: dict, names: list[str], stem: Path, simulated: bool):
    """elpd_loo of each model with its standard error: higher predicts left-out participants better."""
    import matplotlib.pyplot as plt

    elpd = np.array([document["models"][n]["loo"]["elpd"] for n in names])
    se = np.array([document["models"][n]["loo"]["se"] or 0.0 for n in names])
    figure, axis = plt.subplots(figsize=(1.3 * len(names) + 2.5, 3.3))
    axis.bar(names, elpd - elpd.max(), yerr=se, color=figures.COLOURS[0], capsize=4)
    axis.set_ylabel("elpd_loo − best (higher is better)")
    axis.tick_params(axis="x", labelrotation=30, labelsize=8)
    axis.set_title("Model comparison by PSIS-LOO (bars: ±1 SE of each model's elpd)", fontsize=9)
    figures.mark_simulated(figure, simulated)
    return figures.save(figure, stem)


def render_section(document: dict, paths: dict) -> str:
    """The hierarchical fit's section of an HTML report (no page chrome)."""
    parts = [f'<section id="{SECTION_ID}"><h2>Hierarchical Bayesian fit of caregiver models</h2>',
             f"<p>{document['participants']} participants; {html.escape(document['sampler'])}; "
             f"{document['chains']} chains × ({document['warmup']} warm-up + {document['draws']} draws), seed "
             f"{document['seed']}. A fit counts as converged when every R-hat ≤ 1.01 and every bulk and tail ESS ≥ 400."
             "</p>",
             table(["model", "converged", "max R-hat", "min ESS bulk/tail", "divergences", "elpd_loo (SE)", "LOO kind"],
                    [[name, "yes" if b["diagnostics"]["converged"] else "NO", fmt(b["diagnostics"]["max_rhat"], 3),
                      _ess(b["diagnostics"]), str(b.get("divergences", 0)), _elpd(b["loo"]), b["loo"].get("kind", "exact")]
                     for name, b in document["models"].items()])]
    if document.get("notes"):
        parts.append("<ul>" + "".join(f"<li>{html.escape(note)}</li>" for note in document["notes"]) + "</ul>")
    parts += _figure(document, paths, "loo", "LOO model comparison",
                     "Expected log predictive density of each model, leaving one participant out (PSIS-LOO), "
                     "relative to the best; error bars ±1 SE.")
    for name, block in _sampled(document):
        parts.append(f"<h3>{html.escape(name)}: group parameters</h3>")
        parts.append(_grouptable(block))
        parts += _figure(document, paths, f"params_{name}", f"{name} posterior parameters per condition",
                         f"{name}: posterior median of each condition's group median with its 95 % interval, and each "
                         "participant's posterior mean.")
    parts.append("</section>")
    return "\n".join(parts)


def _grouptable(block: dict) -> str:
    rows = []
    for parameter in block["parameters"]:
        for condition, s in block["group"][parameter].items():
            rows.append([parameter, condition, fmt(s["median"], 3), f"{fmt(s['ci95'][0], 3)} – {fmt(s['ci95'][1], 3)}"])
        spread = block["sigma_logit"][parameter]
        rows.append([parameter, "spread σ (logit scale)", fmt(spread["median"], 3),
                     f"{fmt(spread['ci95'][0], 3)} – {fmt(spread['ci95'][1], 3)}"])
        contrast = block["condition_contrasts"].get(parameter)
        if contrast:
            rows.append([parameter, "DOT − non-DOT", fmt(contrast["mean"], 3),
                         f"{fmt(contrast['ci95'][0], 3)} – {fmt(contrast['ci95'][1], 3)} "
                         f"(P > 0: {contrast['p_greater_than_zero']:.2f})"])
    return table(["parameter", "condition", "posterior median", "95 % interval"], rows)


def _ess(checks: dict) -> str:
    if checks["min_ess_bulk"] is None:
        return "—"
    return f"{checks['min_ess_bulk']:.0f} / {checks['min_ess_tail']:.0f}"


def _elpd(loo: dict) -> str:
    return "undefined" if loo["elpd"] is None else f"{loo['elpd']:.1f} ({loo['se']:.1f})"


def section_from_folder(folder: Path) -> tuple[dict, str]:
    """(fit_hierarchical.json, its report section) from a ``fit --method hierarchical --out`` folder."""
    document = read_fit(folder / "fit_hierarchical.json", "hierarchical",
                        "`babblelab fit EXPORT --method hierarchical --out DIR`")
    stems = {"loo": "hierarchical_loo", **{f"params_{n}": f"hierarchical_params_{n}" for n in document["models"]}}
    return document, render_section(document, figures_present(folder, stems))


def render_page(document: dict, paths: dict) -> str:
    return html_page(f"BabbleLab hierarchical model fit: {document['study']}", document["simulated"],
                     render_section(document, paths))
