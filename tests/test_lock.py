"""requirements.lock pins the whole environment: what `make install` put in the venv running the
tests is exactly the lock, so no package arrives at whatever version the registry has that day."""

import re
from importlib import metadata
from pathlib import Path

LOCK = Path(__file__).resolve().parents[1] / "requirements.lock"


def canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def pins(lock: Path) -> dict[str, str]:
    lines = (line.strip() for line in lock.read_text(encoding="utf-8").splitlines())
    return {canonical(name): version for name, version in
            (line.split("==") for line in lines if line and not line.startswith("#"))}


def installed() -> dict[str, str]:
    found = {canonical(dist.metadata["Name"]): dist.version for dist in metadata.distributions()}
    found.pop("babblelab")  # the project itself, installed from the clone
    return found


def test_every_installed_package_is_pinned_at_its_installed_version_and_every_pin_is_installed():
    locked, present = pins(LOCK), installed()
    assert {name: version for name, version in present.items() if name not in locked} == {}, "installed, not in the lock"
    assert {name: version for name, version in locked.items() if name not in present} == {}, "locked, not installed"
    assert {name: (locked[name], version) for name, version in present.items() if locked[name] != version} == {}
