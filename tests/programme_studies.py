"""The small programme study the simulation tests share, with the knobs they turn."""

from __future__ import annotations


def programme_toml(sessions: int = 3, every_days: int = 2, window_days: int = 0, robot: str = "persistent",
                   probes: int = 3, conditions: tuple[str, ...] = ()) -> str:
    """Seed 11, four words, 12 trials a session; ``conditions`` are named after their feedback
    ("dot", "nondot"); none: the default study's."""
    toml = f"""
seed = 11
[vocabulary]
size = 4
[end]
rule = "max_iterations"
max_iterations = 12
[programme]
sessions = {sessions}
every_days = {every_days}
window_days = {window_days}
robot = "{robot}"
retention_trials = {probes}
"""
    return toml + "".join(f'[[conditions]]\nname = "{name}"\nfeedback = "{name}"\n' for name in conditions)
