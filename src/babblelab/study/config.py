"""The study schema.

Every default here is an assumption (the paper publishes no parameter values); each is
listed with its reason in docs/model.md. Unknown keys are errors, so a typo in a study
file is caught instead of silently falling back to a default.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from babblelab.errors import UserError

NEEDS = ("hunger", "thirst", "curiosity")
POSITIVE_EXPRESSIONS = ("happy_arms", "head_nod", "antenna_wag")
NEGATIVE_EXPRESSION = "sad"
POLICIES = ("greedy", "epsilon_greedy", "softmax", "ucb1", "thompson")
LIKERT_ITEMS = {
    "reaction_wanted": "How did you experience the robot's reactions when given an object it wanted?",
    "visual_wanted": "How did you experience the robot's visual response when given an object it wanted?",
    "audible_wanted": "How did you experience the robot's audible response when given an object it wanted?",
    "response_unwanted": "How did you experience the robot's response when given an object it didn't want?",
    "appearance": "What was your impression of the robot's appearance?",
}


class StudyError(UserError):
    """A study file that does not fit the schema; the message names the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ObjectSpec(_Strict):
    id: str = Field(pattern=r"^[a-z][a-z0-9_]{0,31}$")
    label: str = Field(min_length=1, max_length=64)
    key: str = Field(pattern=r"^[0-9a-z]$", description="Keyboard key that gives this object.")
    satisfies: str = Field(description="The need this object's affordance satisfies.")


def _default_objects() -> tuple[ObjectSpec, ...]:
    return (
        ObjectSpec(id="cookie", label="Cookie", key="1", satisfies="hunger"),
        ObjectSpec(id="drink", label="Drink", key="2", satisfies="thirst"),
        ObjectSpec(id="teddy", label="Teddy bear", key="3", satisfies="curiosity"),
    )


class PolicySpec(_Strict):
    name: Literal["greedy", "epsilon_greedy", "softmax", "ucb1", "thompson"] = "epsilon_greedy"
    alpha: float = Field(0.3, gt=0.0, le=1.0, description="Learning rate of Q[h, w].")
    epsilon: float = Field(0.1, ge=0.0, le=1.0)
    temperature: float = Field(0.2, gt=0.0, le=100.0, description="Softmax temperature τ.")
    ucb_c: float = Field(1.0, ge=0.0, le=100.0, description="UCB1 exploration constant.")


class MotivationSpec(_Strict):
    decay: dict[str, float] = Field(
        default_factory=lambda: {"hunger": 0.010, "thirst": 0.012, "curiosity": 0.008},
        description="λ_i per tick.",
    )
    noise: float = Field(0.0, ge=0.0, le=0.1, description="SD of Gaussian noise added per tick.")
    threshold: float = Field(0.5, gt=0.0, le=2.0, description="θ: a need is expressed when max m_i ≥ θ.")
    initial_low: float = Field(0.3, ge=0.0, le=1.0)
    initial_high: float = Field(1.0, ge=0.0, le=1.0)
    satiation: float = Field(1.0, gt=0.0, le=1.0, description="Rise of x_j when an object satisfying j is consumed.")
    max_ticks: int = Field(100_000, ge=1, description="Safety bound on ticks between two trials.")

    @model_validator(mode="after")
    def _check_range(self):
        if self.initial_low > self.initial_high:
            raise ValueError("initial_low must not exceed initial_high")
        for need, rate in self.decay.items():
            if not 0.0 < rate <= 1.0:
                raise ValueError(f"decay.{need} must be in (0, 1], got {rate}")
        return self


class VocabularySpec(_Strict):
    size: int = Field(6, ge=3, le=20)
    seed: int | None = Field(None, description="Fixes the vocabulary for every session; else drawn per session.")
    words: tuple[str, ...] | None = Field(None, description="A fixed vocabulary; overrides size and seed.")

    @field_validator("words")
    @classmethod
    def _check_words(cls, words):
        if words is None:
            return words
        if not 3 <= len(words) <= 20:
            raise ValueError("must list 3 to 20 words")
        for word in words:
            if not word.isascii() or not word.isalpha() or not word.islower() or len(word) > 16:
                raise ValueError(f"{word!r} is not a lowercase word of at most 16 letters")
        if len(set(words)) != len(words):
            raise ValueError("words must be distinct")
        return words


class FeedbackSpec(_Strict):
    dot: dict[str, str] = Field(
        default_factory=lambda: {"hunger": "happy_arms", "thirst": "head_nod", "curiosity": "antenna_wag"},
        description="Need → positive expression under DOT.",
    )


class Condition(_Strict):
    name: str = Field(pattern=r"^[a-z][a-z0-9_-]{0,31}$")
    feedback: Literal["dot", "nondot"]
    policy: PolicySpec | None = Field(None, description="Overrides the study policy in this condition.")


def _default_conditions() -> tuple[Condition, ...]:
    return (Condition(name="dot", feedback="dot"), Condition(name="nondot", feedback="nondot"))


class AllocationSpec(_Strict):
    method: Literal["balanced", "blocked", "seeded"] = "balanced"
    block_size: int = Field(2, ge=1, le=100, description="Participants per condition in one block.")


class EndRule(_Strict):
    rule: Literal["converged", "needs_fulfilled", "max_iterations"] = "converged"
    criterion: float = Field(0.9, gt=-1.0, le=1.0, description="c: MAR needed to converge.")
    window: int = Field(5, ge=1, le=100, description="m: trials in the moving average of rewards.")
    min_iterations: int = Field(5, ge=1, le=10_000)
    max_iterations: int = Field(30, ge=1, le=10_000)
    fulfilled_times: int = Field(3, ge=1, le=1000, description="k for needs_fulfilled.")

    @model_validator(mode="after")
    def _check_bounds(self):
        if self.min_iterations > self.max_iterations:
            raise ValueError("min_iterations must not exceed max_iterations")
        return self


class PerceptionSpec(_Strict):
    kind: Literal["symbolic", "sift"] = "symbolic"
    params: dict[str, float | int | str | bool] = Field(default_factory=dict)


class TextsSpec(_Strict):
    consent: str = (
        "You are invited to take part in a study on how people and robots learn from each other. "
        "You will give a small robot objects when it asks for something. It takes about 10 minutes. "
        "Taking part is voluntary and you may stop at any time. We store your answers under a pseudonym."
    )
    instructions: str = (
        "The robot has needs: it can be hungry, thirsty or curious. When it says a word, give it the "
        "object you think it wants: the cookie, the drink or the teddy bear. Try to remember which "
        "word means which object."
    )
    debrief: str = "Thank you for taking part. The robot learned its words with your help."


class QuestionnairesSpec(_Strict):
    sam: bool = True
    likert: bool = True
    godspeed: bool = False
    comments: bool = True


class UISpec(_Strict):
    caption: bool = Field(True, description="Show the babbled word as a caption.")


class Study(_Strict):
    slug: str = Field("demo", pattern=r"^[a-z0-9][a-z0-9-]{0,63}$")
    title: str = "BabbleLab demo study"
    seed: int = Field(0, ge=0, lt=2**63)
    needs: tuple[str, ...] = NEEDS
    objects: tuple[ObjectSpec, ...] = Field(default_factory=_default_objects)
    vocabulary: VocabularySpec = Field(default_factory=VocabularySpec)
    policy: PolicySpec = Field(default_factory=PolicySpec)
    motivation: MotivationSpec = Field(default_factory=MotivationSpec)
    feedback: FeedbackSpec = Field(default_factory=FeedbackSpec)
    conditions: tuple[Condition, ...] = Field(default_factory=_default_conditions)
    allocation: AllocationSpec = Field(default_factory=AllocationSpec)
    end: EndRule = Field(default_factory=EndRule)
    perception: PerceptionSpec = Field(default_factory=PerceptionSpec)
    texts: TextsSpec = Field(default_factory=TextsSpec)
    questionnaires: QuestionnairesSpec = Field(default_factory=QuestionnairesSpec)
    ui: UISpec = Field(default_factory=UISpec)

    @model_validator(mode="after")
    def _check_references(self):
        if len(set(self.needs)) != len(self.needs) or not 1 <= len(self.needs) <= 8:
            raise ValueError("needs must be 1 to 8 distinct names")
        ids = [o.id for o in self.objects]
        if len(set(ids)) != len(ids):
            raise ValueError("objects: ids must be distinct")
        if len({o.key for o in self.objects}) != len(self.objects):
            raise ValueError("objects: keys must be distinct")
        for obj in self.objects:
            if obj.satisfies not in self.needs:
                raise ValueError(f"objects.{obj.id}.satisfies must be one of {', '.join(self.needs)}, got {obj.satisfies!r}")
        missing = [n for n in self.needs if n not in self.motivation.decay]
        if missing:
            raise ValueError(f"motivation.decay is missing {', '.join(missing)}")
        for need, expression in self.feedback.dot.items():
            if need not in self.needs:
                raise ValueError(f"feedback.dot.{need}: unknown need; needs are {', '.join(self.needs)}")
            if expression not in POSITIVE_EXPRESSIONS:
                raise ValueError(f"feedback.dot.{need} must be one of {', '.join(POSITIVE_EXPRESSIONS)}, got {expression!r}")
        if set(self.feedback.dot) != set(self.needs):
            raise ValueError("feedback.dot must map every need to an expression")
        names = [c.name for c in self.conditions]
        if not names or len(set(names)) != len(names):
            raise ValueError("conditions must be a non-empty list of distinct names")
        return self

    # Derived views used by the engine ---------------------------------------------------------
    def condition(self, name: str) -> Condition:
        for condition in self.conditions:
            if condition.name == name:
                return condition
        raise StudyError(f"unknown condition {name!r}; this study has {', '.join(c.name for c in self.conditions)}")

    def policy_for(self, condition: str) -> PolicySpec:
        return self.condition(condition).policy or self.policy

    def object_index(self, object_id: str) -> int:
        for index, obj in enumerate(self.objects):
            if obj.id == object_id:
                return index
        raise StudyError(f"unknown object {object_id!r}; objects are {', '.join(o.id for o in self.objects)}")

    def affordances(self) -> list[int]:
        """Need index satisfied by each object index."""
        return [self.needs.index(o.satisfies) for o in self.objects]

    def fingerprint(self) -> str:
        """Short hash of the full config, stored with every session."""
        text = json.dumps(self.model_dump(mode="json"), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def with_overrides(self, **changes) -> "Study":
        """A copy with nested changes, re-validated (``policy={"name": "greedy"}``)."""
        data = self.model_dump(mode="python")
        for key, value in changes.items():
            if isinstance(value, dict) and isinstance(data.get(key), dict):
                data[key] = {**data[key], **value}
            else:
                data[key] = value
        return _validate(data, source="override")


def _format_location(location: tuple) -> str:
    return ".".join(str(part) for part in location) or "(top level)"


def _validate(data: dict, source: str) -> Study:
    try:
        return Study.model_validate(data)
    except ValidationError as error:
        first = error.errors()[0]
        where = _format_location(first["loc"])
        message = first["msg"].removeprefix("Value error, ")
        given = first.get("input")
        if isinstance(given, (str, int, float, bool)) and first["type"] != "value_error":
            message += f" (got {given!r})"
        more = f" (and {error.error_count() - 1} more problems)" if error.error_count() > 1 else ""
        raise StudyError(f"{source}: {where}: {message}{more}") from None


def parse_study(text: str, source: str = "study") -> Study:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise StudyError(f"{source}: not valid TOML: {error}") from None
    return _validate(data, source)


def load_study(path: str | Path) -> Study:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StudyError(f"{path}: no such study file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise StudyError(f"{path}: cannot read study file: {error}") from None
    return parse_study(text, source=str(path))


def default_study() -> Study:
    return Study()
