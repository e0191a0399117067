"""Find a caregiver by name, ``path/to/file.py:ClassName`` or ``package.module:ClassName``."""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import sys
from pathlib import Path

from babblelab.caregivers.base import BatchCaregiver, PerSessionCaregivers
from babblelab.caregivers.builtin import BUILTIN
from babblelab.errors import UserError

_PROTOCOL = ("reset", "choose", "observe")


def _module_from_file(path: Path, spec_text: str):
    if not path.is_file():
        raise UserError(f"caregiver {spec_text!r}: no such file {path}")
    name = f"babblelab_plugin_{abs(hash(str(path.resolve())))}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise UserError(f"caregiver {spec_text!r}: {path} is not a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as error:  # the plugin's own code failed: say where, not a traceback
        raise UserError(f"caregiver {spec_text!r}: importing {path} failed: {type(error).__name__}: {error}") from None
    return module


def _module_from_name(module_name: str, spec_text: str):
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError:
        raise UserError(f"caregiver {spec_text!r}: no module named {module_name!r}") from None
    except Exception as error:
        raise UserError(f"caregiver {spec_text!r}: importing {module_name} failed: {type(error).__name__}: {error}") from None


def _plugin_class(spec_text: str):
    location, _, class_name = spec_text.rpartition(":")
    if not location or not class_name:
        raise UserError(f"caregiver {spec_text!r}: expected a built-in name ({', '.join(BUILTIN)}), "
                        "path/to/file.py:ClassName or package.module:ClassName")
    if location.endswith(".py") or "/" in location:
        module = _module_from_file(Path(location), spec_text)
    else:
        module = _module_from_name(location, spec_text)
    cls = getattr(module, class_name, None)
    if not inspect.isclass(cls):
        raise UserError(f"caregiver {spec_text!r}: {location} has no class {class_name!r}")
    missing = [m for m in _PROTOCOL if not callable(getattr(cls, m, None))]
    if missing:
        raise UserError(f"caregiver {spec_text!r}: class {class_name} lacks {', '.join(missing)} "
                        "(a caregiver needs reset, choose and observe)")
    return cls


def _construct(cls, params: dict, spec_text: str, plugin: bool = False):
    """``cls(**params)``; a plugin's constructor may fail any way it likes, a built-in's only by refusing a parameter."""
    try:
        return cls(**params)
    except (TypeError, ValueError) as error:
        raise UserError(f"caregiver {spec_text!r}: bad parameters {params}: {error}") from None
    except Exception as error:
        if not plugin:
            raise
        raise UserError(f"caregiver {spec_text!r}: its constructor raised {type(error).__name__}: {error}") from None


def load_caregiver(spec_text: str, params: dict | None = None, population=None) -> BatchCaregiver:
    """A batch caregiver ready for ``reset``; user classes are wrapped per session. With a
    ``population`` (caregivers.population) each session draws the parameters ``params`` does not fix."""
    params = dict(params or {})
    if population is not None:
        if spec_text != population.model:
            raise UserError(f"--caregiver-population is a population of {population.model!r}, "
                            f"but the caregiver is {spec_text!r}")
        caregiver = _construct(BUILTIN[spec_text], params, spec_text)
        caregiver.population = population
        return caregiver
    if spec_text in BUILTIN:
        return _construct(BUILTIN[spec_text], params, spec_text)
    if ":" not in spec_text:
        raise UserError(f"unknown caregiver {spec_text!r}; built-in caregivers are {', '.join(BUILTIN)}, "
                        "or give path/to/file.py:ClassName or package.module:ClassName")
    cls = _plugin_class(spec_text)
    if getattr(cls, "batched", False) and issubclass(cls, BatchCaregiver):
        return _construct(cls, params, spec_text, plugin=True)
    _construct(cls, params, spec_text, plugin=True)  # fail now on bad parameters, not inside the batch
    return PerSessionCaregivers(lambda: cls(**params), label=spec_text)
