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


def progression_toml(after: str, add_words: int = 2) -> str:
    """One [[programme.progression]] rule, to append to a study."""
    return f'\n[[programme.progression]]\nafter = "{after}"\nadd_words = {add_words}\n'


def memory_programme_toml(robot: str = "persistent", probes: int = 3, grows: str | None = None) -> str:
    """The two-condition memory-training programme the export and analysis tests simulate: 3 sessions
    two days apart, a day's window, up to 16 trials a session until the robot converges; with
    ``grows`` ("converged" or "any"), a progression rule adding two words after such sessions."""
    return f"""
slug = "memory-programme"
title = "Memory training with the robot"
[[conditions]]
name = "dot"
feedback = "dot"
[[conditions]]
name = "nondot"
feedback = "nondot"
[end]
rule = "converged"
max_iterations = 16
[programme]
sessions = 3
every_days = 2
window_days = 1
robot = "{robot}"
retention_trials = {probes}
""" + (progression_toml(grows) if grows else "")
