"""``analyze``: from a study source to report.html, figures, tables and stats.json."""

from __future__ import annotations

import json
from pathlib import Path

from babblelab import figures
from babblelab.analysis.adherence import ProgrammeSource, read_programme_source
from babblelab.analysis.report import sections
from babblelab.analysis.report.html import render_html
from babblelab.analysis.report.numbers import Stage, core_numbers, plain, silent
from babblelab.analysis.report.section import SectionInput
from babblelab.analysis.report.tables import write_core_tables
from babblelab.errors import UserError
from babblelab.stats.scalar import DEFAULT_RESAMPLES
from babblelab.tables.load import (
    SAM_DIMENSIONS,
    StudyData,
    load_source,
    looks_like_url,
    register_source_loader,
    select_sessions,
)


def _load_database(url: str, study: str | None) -> StudyData:
    """A database URL's study. The store, SQLAlchemy and the password hasher load only here:
    they are over half a second of every analysis of an export folder."""
    from babblelab.tables.db_source import load_database

    return load_database(url, study)


register_source_loader(looks_like_url, _load_database)


def analyze(
    source: str,
    out_dir: str | Path,
    study: str | None = None,
    include_pilot: bool = False,
    include_simulated: bool | None = None,
    seed: int = 0,
    n_resamples: int = DEFAULT_RESAMPLES,
    fit_dir: str | Path | None = None,
    stage: Stage = silent,
) -> dict:
    """Analyse a study and write the report folder; returns the stats.json content.

    ``include_simulated``: None analyses what is there but refuses a simulated/real mix,
    True allows the mix, False drops simulated sessions. The report embeds the model fit of
    ``fit_dir`` (a ``babblelab fit --out`` folder: maximum likelihood, hierarchical or both), or of
    ``OUT/fit`` when that holds one.
    ``stage(what)`` wraps each step that can take a while (reading, model, tests, figures, writing).
    """
    out = Path(out_dir)
    fit_folder = Path(fit_dir) if fit_dir is not None else (out / "fit" if _holds_a_fit(out / "fit") else None)
    with stage(f"reading {source}"):
        data = select_sessions(load_source(str(source), study), include_pilot, include_simulated)
        programme = _programme_source(str(source), data)
    fits = _fit_sections(fit_folder, data) if fit_folder else []
    result = compute_stats(data, seed=seed, n_resamples=n_resamples, include_pilot=include_pilot, stage=stage,
                           programme=programme)
    for document, _ in fits:
        summary = {"models": list(document["models"]), "participants": document.get("participants")}
        if document["method"] == "hierarchical":
            summary["converged"] = all(b["diagnostics"]["converged"] for b in document["models"].values())
        result.setdefault("fit", {"folder": str(fit_folder), "method": document["method"], **summary})
        result["fit"].setdefault(document["method"], summary)
    fit_section = "\n".join(section for _, section in fits)
    out.mkdir(parents=True, exist_ok=True)
    with stage("drawing figures"):
        figure_paths = draw_figures(result, out / "figures")
    with stage("writing tables, stats.json and report.html"):
        write_tables(result, out / "tables")
        (out / "stats.json").write_text(json.dumps(result, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        (out / "report.html").write_text(render_html(result, figure_paths, fit_section), encoding="utf-8")
    return result


def _programme_source(source: str, data: StudyData) -> ProgrammeSource | None:
    """The adherence table beside a programme's sessions (read only when some session is one's)."""
    from babblelab.analysis.programme import programme_sessions

    if "programme_session" not in data.sessions.columns or programme_sessions(data.sessions).empty:
        return None
    return read_programme_source(source, data.study)


FIT_FILES = ("fit.json", "fit_hierarchical.json")  # maximum likelihood, hierarchical


def _holds_a_fit(folder: Path) -> bool:
    return any((folder / name).is_file() for name in FIT_FILES)


def _fit_sections(folder: Path, data: StudyData) -> list[tuple[dict, str]]:
    """Each fit's report section (maximum likelihood first), refused before anything is written
    when a fit is of other data."""
    from babblelab.fit import hierarchical_report, report  # fit draws on this package's HTML helpers

    if not _holds_a_fit(folder):
        raise UserError(f"--fit {folder}: no fit.json or fit_hierarchical.json there; write one with "
                        f"`babblelab fit EXPORT --out {folder}` (or with --method hierarchical)")
    readers = {"fit.json": report.section_from_folder, "fit_hierarchical.json": hierarchical_report.section_from_folder}
    fits = []
    for name, read in readers.items():
        if not (folder / name).is_file():
            continue
        document, section = read(folder)
        if document.get("study") != data.study or bool(document.get("simulated")) != bool(data.simulated):
            kind = "simulated" if document.get("simulated") else "real"
            raise UserError(f"{folder / name} is a fit of {kind} study {document.get('study')!r}, not of the "
                            f"analysed study {data.study!r}: fit this export (`babblelab fit SOURCE --out {folder}`)")
        fits.append((document, section))
    return fits


def compute_stats(data: StudyData, *, seed: int, n_resamples: int, include_pilot: bool,
                  stage: Stage = silent, programme: ProgrammeSource | None = None) -> dict:
    """stats.json: the core blocks, then each section the study has something for, then the warnings."""
    warnings: list[str] = []
    result = core_numbers(data, seed=seed, n_resamples=n_resamples, include_pilot=include_pilot, warnings=warnings,
                          stage=stage)
    with stage("the report's other sections"):
        for section in sections.SECTIONS:
            block = section.compute(SectionInput(data, seed, n_resamples, warnings, result, programme))
            if block is not None:
                result[section.key] = block
    result["warnings"] = list(dict.fromkeys(warnings))  # by_condition and by_feedback often coincide
    return plain(result)


def draw_figures(result: dict, folder: Path) -> dict[str, list[Path]]:
    """Fig. 3, Fig. 4 and the Kaplan–Meier curves, then each present section's figures."""
    simulated, conv = result["simulated"], result["convergence"]
    labels = {c: curve["label"] for c, curve in result["fig3"].items()}
    paths = {
        "fig3": figures.plot_mar_curves(result["fig3"], simulated, folder / "fig3_mar", conv["window"], conv["level"]),
        "fig4": figures.plot_sam(result["fig4"]["groups"], SAM_DIMENSIONS, simulated, folder / "fig4_sam"),
        "survival": figures.plot_survival(
            {c: {**km["curve"], "n": km["n"], "label": labels.get(c, c)} for c, km in conv["by_condition"].items()},
            simulated, folder / "convergence_km", conv["level"],
        ),
    }
    for section in sections.SECTIONS:
        if section.draw is not None and section.key in result:
            paths.update(section.draw(result[section.key], folder, simulated))
    return paths


def write_tables(result: dict, folder: Path) -> None:
    """Every CSV table; a section without a block removes its tables an earlier run left in a reused folder."""
    write_core_tables(result, folder)
    for section in sections.SECTIONS:
        if section.key in result and section.write_tables is not None:
            section.write_tables(result[section.key], folder)
        else:
            for name in section.tables:
                (folder / name).unlink(missing_ok=True)
