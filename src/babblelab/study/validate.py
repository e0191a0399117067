"""Checking a study file: every problem at once, each with its field and line.

Three passes, all without a database:
1. TOML syntax (``tomllib``; its message carries the line);
2. the schema (pydantic, in strict mode, so ``likert = "no"`` is a type error and never
   a true value);
3. the semantic checks of ``babblelab.study.checks`` (references between sections, DOT
   that is really differential, object pictures that exist), also run when pass 2 failed:
   the sections with schema errors fall back to defaults, and checks that involve them
   are skipped, so their findings are never about defaults the author did not write.

Fields are written ``objects[2].satisfies``: list items numbered from 1, as a person
counts the ``[[objects]]`` tables of a file.
"""

from __future__ import annotations

import json
import re
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from babblelab.study.lines import key_lines, line_of


@dataclass(frozen=True)
class Problem:
    field: str
    line: int | None
    message: str

    def describe(self, source: str) -> str:
        where = f"{source}:{self.line}" if self.line else source
        return f"{where}: {self.field}: {self.message}" if self.field else f"{where}: {self.message}"


@dataclass
class Report:
    """The outcome of checking one study file; ``study`` is None when there are errors."""

    source: str
    errors: list[Problem] = field(default_factory=list)
    warnings: list[Problem] = field(default_factory=list)
    study: Any = None

    @property
    def ok(self) -> bool:
        return not self.errors

    def as_json(self) -> dict[str, Any]:
        return {"ok": self.ok, "errors": [asdict(p) for p in self.errors],
                "warnings": [asdict(p) for p in self.warnings]}

    def message(self) -> str:
        """All errors, one per line, for a ``StudyError``."""
        lines = [p.describe(self.source) for p in self.errors]
        if len(lines) > 1:
            lines.insert(0, f"{self.source}: {len(lines)} problems")
        return "\n".join(lines)


def field_name(path: tuple) -> str:
    """``("objects", 1, "satisfies")`` -> ``objects[2].satisfies`` (items counted from 1)."""
    text = ""
    for part in path:
        text += f"[{part + 1}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def check_text(text: str, source: str = "study", base_dir: Path | None = None) -> Report:
    """Check a study file's text; with ``base_dir`` (the file's folder) also its object pictures."""
    report = Report(source)
    text = text.removeprefix("\ufeff")  # Windows editors save UTF-8 with a byte-order mark, which TOML does not expect
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        report.errors.append(_toml_problem(error))
        return report
    lines = key_lines(text)
    problems, study, broken = _schema_pass(data)
    report.errors += [_locate(path, message, lines) for path, message in problems]
    if study is not None:
        from babblelab.study.checks import run_checks

        errors, warnings = run_checks(study, data, base_dir, skip_sections=broken)
        report.errors += [_locate(path, message, lines) for path, message in errors]
        report.warnings += [_locate(path, message, lines) for path, message in warnings]
    report.errors.sort(key=lambda p: (p.line or 0, p.field))
    report.warnings.sort(key=lambda p: (p.line or 0, p.field))
    if report.ok:
        report.study = study
    return report


def check_data(data: dict[str, Any], source: str) -> Report:
    """Check an already-parsed config (overrides made in code); no lines, no pictures."""
    report = Report(source)
    problems, study, broken = _schema_pass(data)
    report.errors += [Problem(field_name(path), None, message) for path, message in problems]
    if study is not None:
        from babblelab.study.checks import run_checks

        errors, warnings = run_checks(study, data, None, skip_sections=broken)
        report.errors += [Problem(field_name(path), None, message) for path, message in errors]
        report.warnings += [Problem(field_name(path), None, message) for path, message in warnings]
    if report.ok:
        report.study = study
    return report


def check_file(path: str | Path) -> Report:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return Report(str(path), errors=[Problem("", None, "no such study file")])
    except (OSError, UnicodeDecodeError) as error:
        return Report(str(path), errors=[Problem("", None, f"cannot read study file: {error}")])
    return check_text(text, source=str(path), base_dir=path.parent)


# Passes -------------------------------------------------------------------------------------

_TOML_LINE = re.compile(r"\(at line (\d+), column \d+\)")


def _toml_problem(error: tomllib.TOMLDecodeError) -> Problem:
    text = str(error)
    found = _TOML_LINE.search(text)
    line = int(found.group(1)) if found else None
    return Problem("", line, f"not valid TOML: {_TOML_LINE.sub('', text).strip()}")


def _schema_pass(data: dict[str, Any]) -> tuple[list[tuple[tuple, str]], Any, set[str]]:
    """Schema problems (data path, message); the study, with broken sections at their defaults; their names."""
    from babblelab.study.config import Study

    try:
        return [], _strict(Study, data), set()
    except ValidationError as error:
        problems = _merge(error, data)
    broken = {str(path[0]) for path, _ in problems if path}
    repaired = {key: value for key, value in data.items() if key not in broken}
    try:
        study = _strict(Study, repaired)
    except ValidationError:
        study = None
    if not all(path for path, _ in problems):  # a whole-file problem: nothing is safe to check further
        study = None
    return problems, study, broken


def _strict(model: Any, data: dict[str, Any]) -> Any:
    # JSON mode keeps strict types (no "no" -> True, no "0.3" -> 0.3) while accepting TOML arrays as tuples.
    return model.model_validate_json(json.dumps(data, default=str), strict=True)


def _merge(error: ValidationError, data: dict[str, Any]) -> list[tuple[tuple, str]]:
    """One problem per data path; the alternatives of a union ("a number or a string") joined."""
    merged: dict[tuple, list[str]] = {}
    items = [(item, _data_path(item["loc"], data)) for item in error.errors()]
    for item, path in items:
        if item["type"] == "too_short" and any(p[:len(path)] == path and p != path for _, p in items):
            continue  # a list left short only because its own items failed: those are the problems
        merged.setdefault(path, [])
        message = _message(item)
        if message not in merged[path]:
            merged[path].append(message)
    return [(path, " or ".join(messages)) for path, messages in merged.items()]


def _message(item: Mapping[str, Any]) -> str:
    message = item["msg"].removeprefix("Value error, ")
    given = item.get("input")
    if item["type"] == "missing":
        return "required key is missing"
    if item["type"] == "extra_forbidden":
        return "unknown key (not part of the study schema; check its spelling)"
    if isinstance(given, (str, int, float, bool)) and item["type"] != "value_error":
        message += f" (got {given!r})"
    return message


def _data_path(loc: tuple, data: Any) -> tuple:
    """Pydantic's location with its type tags (``float``, ``function-after[…]``) dropped."""
    path, node = [], data
    for position, part in enumerate(loc):
        if (isinstance(node, dict) and isinstance(part, str) and part in node) or (isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node)):
            path.append(part)
            node = node[part]  # type: ignore[index]  # the test above matched the key to the container
        elif isinstance(node, dict) and isinstance(part, str) and position == len(loc) - 1:
            path.append(part)  # a key that is missing from its table
            node = None
    return tuple(path)


def _locate(path: tuple, message: str, lines: dict) -> Problem:
    return Problem(field_name(path), line_of(lines, path), message)
