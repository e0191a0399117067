"""Study configuration: the TOML file a researcher writes, validated by a schema."""

from babblelab.study.config import (
    Condition,
    EndRule,
    ObjectSpec,
    PolicySpec,
    Study,
    StudyError,
    default_study,
    load_study,
    parse_study,
)

__all__ = [
    "Condition",
    "EndRule",
    "ObjectSpec",
    "PolicySpec",
    "Study",
    "StudyError",
    "default_study",
    "load_study",
    "parse_study",
]
