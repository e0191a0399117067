"""The study schema.

Every default here is an assumption (the paper publishes no parameter values); each is
listed with its reason in docs/model.md. Unknown keys are errors, so a typo in a study
file is caught instead of silently falling back to a default.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Annotated, Literal
from urllib.parse import quote

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from babblelab import i18n
from babblelab.bodies.views import ViewName, view_of
from babblelab.errors import UserError
from babblelab.mind.feedback import POSITIVE, SAD

NEEDS = ("hunger", "thirst", "curiosity")
POSITIVE_EXPRESSIONS = POSITIVE
NEGATIVE_EXPRESSION = SAD
POLICIES = ("greedy", "epsilon_greedy", "softmax", "ucb1", "thompson")
MAX_VOCABULARY = 20  # words a robot can hold (the vocabulary size and a programme's growth)
# The paper's Table 1; each item's wording is the catalogue's "likert.<id>".
LIKERT_ITEMS = ("reaction_wanted", "visual_wanted", "audible_wanted", "response_unwanted", "appearance")
LIKERT_LABELS = {  # each item's label in the paper's Table 1, by its questionnaires.csv column (1: negative, 5: positive)
    "likert_reaction_wanted": "The robot's reactions when given an object it wanted",
    "likert_visual_wanted": "The robot's visual response when given an object it wanted",
    "likert_audible_wanted": "The robot's audible response when given an object it wanted",
    "likert_response_unwanted": "The robot's response when given an object it did not want",
    "likert_appearance": "Impression of the robot's appearance",
}


class StudyError(UserError):
    """A study file that does not fit the schema; the message names the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


NeedName = Annotated[str, Field(pattern=r"^[a-z][a-z0-9_]{0,31}$")]


class ObjectSpec(_Strict):
    id: str = Field(pattern=r"^[a-z][a-z0-9_]{0,31}$",
                    description="Short name of the object, used in the data (lowercase letters, digits, _).")
    label: str | None = Field(
        None, min_length=1, max_length=64,
        description="Name shown to participants; by default the catalogue's \"object.<id>\" in the study's language "
                    "(there is one for cookie, drink and teddy).",
    )
    key: str = Field(pattern=r"^[0-9a-z]$", description="Keyboard key that gives this object.")
    satisfies: str = Field(description="The need this object's affordance satisfies (one of `needs`).")
    image: str | None = Field(
        None, min_length=1, max_length=200,
        description="A picture of the object, a PNG or JPEG file relative to the study file "
                    "(e.g. \"objects/ball.png\"; 32 to 2048 pixels a side, at most 2 MB). It is shown in the app "
                    "and is what the robot's eye sees. Without it the built-in drawing of cookie, drink or teddy "
                    "is used, and other objects are shown as a labelled card.",
    )


def _default_objects() -> tuple[ObjectSpec, ...]:
    return (
        ObjectSpec(id="cookie", key="1", satisfies="hunger"),
        ObjectSpec(id="drink", key="2", satisfies="thirst"),
        ObjectSpec(id="teddy", key="3", satisfies="curiosity"),
    )


class PolicySpec(_Strict):
    name: Literal["greedy", "epsilon_greedy", "softmax", "ucb1", "thompson"] = Field(
        "epsilon_greedy", description="How the robot picks a word for a need from its values Q[h, ·].")
    alpha: float = Field(0.3, gt=0.0, le=1.0, description="Learning rate of Q[h, w].")
    epsilon: float = Field(0.1, ge=0.0, le=1.0, description="ε of epsilon_greedy: chance of a uniformly random word.")
    temperature: float = Field(0.2, gt=0.0, le=100.0, description="Softmax temperature τ.")
    ucb_c: float = Field(1.0, ge=0.0, le=100.0, description="UCB1 exploration constant.")
    ties: Literal["uniform", "first"] = Field(
        "uniform", description="How greedy, ε-greedy and UCB1 pick among words of equal value: uniformly at "
        "random, or always the first in vocabulary order (what argmax does).")
    initial_q: float = Field(0.0, ge=-10.0, le=10.0, description="Q[h, w] before any trial.")


class RewardSpec(_Strict):
    # Dumped as "from" (the TOML key), so a dumped study reads back and study.json matches the file.
    model_config = ConfigDict(extra="forbid", frozen=True, validate_by_name=True, validate_by_alias=True,
                              serialize_by_alias=True)

    success: float = Field(1.0, ge=-10.0, le=10.0, description="r in the word update when the need was satisfied.")
    failure: float = Field(-1.0, ge=-10.0, le=10.0, description="r in the word update when it was not.")
    from_: Literal["affordance", "perception"] = Field(
        "affordance", alias="from", description="What judges the need satisfied: the given object's true "
        "affordance, or the need the visual perception module predicts for it (as in the paper).")

    @model_validator(mode="after")
    def _check_order(self):
        if self.success <= self.failure:
            raise ValueError("success must be larger than failure")
        return self


class MotivationSpec(_Strict):
    decay: dict[str, Annotated[float, Field(gt=0.0, le=1.0)]] = Field(
        default_factory=lambda: {"hunger": 0.010, "thirst": 0.012, "curiosity": 0.008},
        description="λ_i per tick, one rate in (0, 1] for every need.",
    )
    noise: float = Field(0.0, ge=0.0, le=0.1, description="SD of Gaussian noise added per tick.")
    threshold: float = Field(0.5, gt=0.0, le=2.0, description="θ: a need is expressed when max m_i ≥ θ.")
    initial_low: float = Field(0.3, ge=0.0, le=1.0, description="Lowest initial x_i, drawn uniformly per need.")
    initial_high: float = Field(1.0, ge=0.0, le=1.0, description="Highest initial x_i.")
    satiation: float = Field(1.0, gt=0.0, le=1.0, description="Rise of x_j when an object satisfying j is consumed.")
    max_ticks: int = Field(100_000, ge=1, description="Safety bound on ticks between two trials.")

    @model_validator(mode="after")
    def _check_range(self):
        if self.initial_low > self.initial_high:
            raise ValueError("initial_low must not exceed initial_high")
        return self


class VocabularySpec(_Strict):
    size: int = Field(6, ge=3, le=MAX_VOCABULARY, description="Number of words drawn for the robot's vocabulary.")
    # The same range as the study's root seed: both go to the counter-based streams as unsigned
    # integers, where -1 ended a simulation in "internal error: OverflowError".
    seed: int | None = Field(None, ge=0, lt=2**63,
                             description="Fixes the vocabulary for every session; else drawn per session.")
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
        description="Need → positive expression under DOT (happy_arms, head_nod or antenna_wag); every need "
                    "needs its own expression, or the feedback is not differential.",
    )
    common: Literal["happy_arms", "head_nod", "antenna_wag"] = Field(
        "happy_arms", description="The one positive expression every success shows under common-outcome feedback.",
    )


class Condition(_Strict):
    name: str = Field(pattern=r"^[a-z][a-z0-9_-]{0,31}$", description="Name of the condition, used in the data.")
    feedback: Literal["dot", "nondot", "common"] = Field(
        description="dot: a need-specific positive expression; nondot: a random positive expression; "
                    "common: the same positive expression (feedback.common) for every need.")
    policy: PolicySpec | None = Field(None, description="Overrides the study policy in this condition.")


def _default_conditions() -> tuple[Condition, ...]:
    return (Condition(name="dot", feedback="dot"), Condition(name="nondot", feedback="nondot"))


class AllocationSpec(_Strict):
    method: Literal["balanced", "blocked", "seeded"] = Field(
        "balanced", description="How participants are assigned to conditions.")
    block_size: int = Field(2, ge=1, le=100, description="Participants per condition in one block.")


class EndRule(_Strict):
    rule: Literal["converged", "needs_fulfilled", "max_iterations"] = Field(
        "converged", description="When a session ends: MAR ≥ criterion after min_iterations; every need "
                                 "satisfied fulfilled_times; or after max_iterations.")
    criterion: float = Field(0.9, gt=-1.0, le=1.0, description="c: MAR needed to converge.")
    window: int = Field(5, ge=1, le=100, description="m: trials in the moving average of rewards.")
    min_iterations: int = Field(5, ge=1, le=10_000, description="Fewest trials before a session may end.")
    max_iterations: int = Field(30, ge=1, le=10_000, description="Most trials; a session always ends here.")
    fulfilled_times: int = Field(3, ge=1, le=1000, description="k for needs_fulfilled.")
    abandon_after_minutes: float = Field(
        30.0, gt=0, le=10_080,
        description="A live session with no activity for this long is ended as abandoned (a session_ended event "
                    "with reason abandoned, written by the server's sweep): it stops counting as running and is "
                    "censored in the analysis unless it had already converged.")

    @model_validator(mode="after")
    def _check_bounds(self):
        if self.min_iterations > self.max_iterations:
            raise ValueError("min_iterations must not exceed max_iterations")
        return self


class PerceptionSpec(_Strict):
    kind: Literal["symbolic", "sift"] = Field(
        "symbolic", description="symbolic: the robot is told the object's identity; sift: it learns from images.")
    params: dict[str, float | int | str | bool] = Field(
        default_factory=dict, description="Parameters of the perceiver (see docs/perception.md).")

    @model_validator(mode="after")
    def _check_params(self):
        """An unknown name, a wrong type or a value out of range is the study file's error, found
        when it is read rather than when a session first looks at an image."""
        if self.params:
            from babblelab.mind.perception.sift import PerceptionParams  # OpenCV loads only for such a study

            PerceptionParams.from_mapping(self.params)
        return self


# Shorthands kept from before the catalogues: each rewords one key in the study's language.
_TEXT_SHORTHANDS = {"consent": "consent.text", "instructions": "instructions.text", "debrief": "debrief.text"}


class TextsSpec(_Strict):
    """The study's own wording of any catalogue text: a `[texts.<language>]` table of
    `"<message key>" = "text"` rewords it for the study (docs/languages.md lists the keys)."""

    model_config = ConfigDict(extra="allow", frozen=True)
    consent: str | None = Field(
        None,
        description="Shown before the session; the participant agrees to it. Shorthand for the study language's "
                    "\"consent.text\"; left out, the catalogue's.")
    instructions: str | None = Field(
        None,
        description="Shown before the first trial. Shorthand for \"instructions.text\"; left out, the catalogue's, "
                    "written from the study's own needs and objects (\"…it can be hungry, thirsty or curious… the "
                    "cookie, the drink or the teddy bear…\").")
    debrief: str | None = Field(
        None, description="Shown at the end. Shorthand for \"debrief.text\"; left out, the catalogue's.")

    @model_validator(mode="before")
    @classmethod
    def _check_languages(cls, data):
        if not isinstance(data, dict):
            return data
        checked = {}
        for name, value in data.items():
            if name in _TEXT_SHORTHANDS:
                if isinstance(value, str) and not value.strip():
                    raise ValueError(f"{name} must not be empty; leave it out for the catalogue's text")
                checked[name] = value
                continue
            if name not in i18n.languages():
                raise ValueError(f"{name}: not a language with a catalogue ({', '.join(i18n.languages())}) "
                                 f"nor one of {', '.join(_TEXT_SHORTHANDS)}")
            if not isinstance(value, dict):
                raise ValueError(f"{name} must be a table of \"<message key>\" = \"text\"")
            checked[name] = _checked_rewordings(name, i18n.flatten(value))
        return checked

    def rewordings(self, language: str) -> dict[str, str]:
        """The study's rewording of each catalogue key it rewords in ``language``."""
        return dict((self.model_extra or {}).get(language, {}))


def _checked_rewordings(language: str, table: dict[str, object]) -> dict[str, str]:
    for key, text in table.items():
        if not isinstance(text, str):
            raise ValueError(f"{language}.{key} must be a string")
        try:
            i18n.check_text(key, text)
        except i18n.CatalogueError as error:
            raise ValueError(f"{language}: {error}") from None
    return dict(table)  # type: ignore[arg-type]


class QuestionnairesSpec(_Strict):
    sam: bool = Field(True, description="Ask the Self-Assessment Manikin (valence, arousal, dominance; pictures).")
    likert: bool = Field(True, description="Ask the five Likert items of the seed paper's Table 1.")
    godspeed: bool = Field(False, description="Ask the Godspeed questionnaire (Bartneck et al. 2009).")
    godspeed_wording: Literal["published", "plain"] = Field(
        "published",
        description="Godspeed anchors as published (\"godspeed.<item>.left/right\") or in plain words "
                    "(\"godspeed_plain.<item>.left/right\", e.g. \"Quiet and still\" for \"Quiescent\"); "
                    "plain wording is not the validated instrument.",
    )
    comments: bool = Field(True, description="Ask for free-text comments.")


class DatasetSpec(_Strict):
    """Who made the data and how it may be used: the export's Psych-DS description."""

    author: tuple[str, ...] = Field((), description="Authors of the dataset, in order (e.g. \"Ada Lovelace\").")
    license: str | None = Field(None, max_length=200,
                                description="Licence of the data, e.g. \"CC-BY-4.0\" or a licence URL.")
    citation: str | None = Field(None, max_length=2000, description="How to cite the dataset or its paper.")
    funder: tuple[str, ...] = Field((), description="Funders of the research.")
    url: str | None = Field(None, pattern=r"^https?://\S+$", description="Where the dataset is published.")
    description: str | None = Field(None, max_length=5000,
                                    description="A description of the dataset; else one is written from the study.")


class UISpec(_Strict):
    caption: bool = Field(True, description="Show the babbled word as a caption.")
    outcome_text: bool = Field(True, description="Write \"The robot is happy/sad\" after each object; off, the "
                               "participant has only the robot's expression and sound.")


# The URL parameter that carries a panel's participant id, when the study file does not name one.
DEFAULT_ID_PARAMS = {"prolific": "PROLIFIC_PID", "sona": "id"}
COMPLETION_URL_FIELDS = ("code", "external_id")
_URL_PARAM = r"^[A-Za-z0-9_.-]{1,64}$"


class RecruitmentSpec(_Strict):
    """How participants come from a recruitment panel (docs/recruitment.md); without this table, from none."""

    provider: Literal["none", "prolific", "sona", "generic"] = Field(
        "none", description="The recruitment panel (none: links carry no panel id); sets the default id_param.")
    id_param: str | None = Field(
        None, pattern=_URL_PARAM,
        description="URL parameter holding the panel's participant id (default PROLIFIC_PID for prolific, "
                    "id for sona; required for generic).")
    keep_params: tuple[str, ...] = Field(
        (), description="Other URL parameters stored with the participant, e.g. [\"STUDY_ID\", \"SESSION_ID\"].")
    completion_url: str | None = Field(
        None, max_length=2000,
        description="Where the finished participant goes back to: an http(s) URL template with {code} "
                    "and optionally {external_id}, e.g. https://app.prolific.com/submissions/complete?cc={code}.")
    completion_code: str | None = Field(
        None, pattern=r"^[A-Za-z0-9_-]{1,40}$",
        description="One fixed completion code for everyone (a Prolific study's code); "
                    "unset: each session gets its own random code.")
    allow_repeats: bool = Field(
        False, description="Whether the same panel id may take part again after finishing (else 409).")

    @field_validator("keep_params")
    @classmethod
    def _check_keep_params(cls, names):
        for name in names:
            if not re.fullmatch(_URL_PARAM, name):
                raise ValueError(f"{name!r} is not a URL parameter name (letters, digits, _ . -)")
        if len(set(names)) != len(names):
            raise ValueError("names must be distinct")
        return names

    @field_validator("completion_url")
    @classmethod
    def _check_completion_url(cls, url):
        if url is None:
            return url
        if not re.match(r"^https?://[^\s/]+", url) or any(c.isspace() for c in url):
            raise ValueError(f"must be an http:// or https:// URL without spaces, got {url!r}")
        for name in re.findall(r"\{([^{}]*)\}", url):
            if name not in COMPLETION_URL_FIELDS:
                raise ValueError(f"unknown placeholder {{{name}}}; use {{code}} and {{external_id}}")
        return url

    @model_validator(mode="after")
    def _check_id_param(self):
        if self.id_param is None and self.provider == "generic":
            raise ValueError("id_param is required for provider generic (the URL parameter with the panel's id)")
        if self.provider == "none" and (self.id_param or self.keep_params or self.completion_url
                                        or self.completion_code or self.allow_repeats):
            raise ValueError('provider is required: "prolific", "sona" or "generic" (none takes no other keys)')
        if self.participant_id_param in self.keep_params:
            raise ValueError(f"keep_params must not repeat the id parameter {self.participant_id_param!r}")
        return self

    @property
    def participant_id_param(self) -> str:
        return self.id_param or DEFAULT_ID_PARAMS.get(self.provider, "")

    def completion_link(self, code: str, external_id: str | None) -> str | None:
        """The completion URL with the code (and the panel id, URL-encoded) filled in."""
        if self.completion_url is None:
            return None
        return (self.completion_url.replace("{code}", quote(code, safe=""))
                .replace("{external_id}", quote(external_id or "", safe="")))


class ProgressionRule(_Strict):
    """What grows between two sessions of a programme, and when ([[programme.progression]] tables, applied in order)."""

    after: Literal["converged", "any"] = Field(
        "converged", description="When the rule applies: after a session in which the robot converged, or after "
                                 "any session that was done.")
    add_words: int = Field(1, ge=1, le=17, description="Words added to the robot's vocabulary for the next "
                                                       "session (drawn like the first ones; the robot keeps its "
                                                       "values for the words it knew, new words start at initial_q).")


class ProgrammeSpec(_Strict):
    """A training programme: each participant comes back for several sessions over days or weeks
    (docs/programme.md). With `sessions = 1`, the default, the study is not a programme."""

    sessions: int = Field(1, ge=1, le=100, description="Sessions per participant; 1 is a one-off study.")
    every_days: int = Field(
        7, ge=0, le=365,
        description="Days from one session's due date to the next one's, counted from the first session "
                    "(0: sessions may follow one another at once).")
    window_days: int = Field(
        2, ge=0, le=365,
        description="Days after its due date a session may still be done (late); after them it counts as missed. "
                    "Must be smaller than every_days, so that one window closes before the next session is due.")
    robot: Literal["persistent", "fresh"] = Field(
        "persistent", description="persistent: each session's robot starts from what it had learned by the end of "
                                  "the participant's previous session (its values, vocabulary and perception, rebuilt "
                                  "from the log); fresh: every session starts a new robot.")
    timezone: str = Field(
        "UTC", min_length=1, max_length=64,
        description="IANA time zone of the participants' days (e.g. \"Europe/Stockholm\"): due dates, late and "
                    "missed are counted in its calendar days.")
    progression: tuple[ProgressionRule, ...] = Field(
        (), description="What grows from one session to the next ([[programme.progression]] tables).")
    retention_trials: int = Field(
        0, ge=0, le=20,
        description="Retention probes at the start of every later session (2 and on): trials in which the robot "
                    "says, for a need, the word it had learned best and the participant gives an object, with no "
                    "feedback at all. The robot neither learns from them nor reacts; they are recorded apart from "
                    "the training trials. Needs robot = \"persistent\" (the words to remember are the robot's).")

    @field_validator("timezone")
    @classmethod
    def _check_timezone(cls, name):
        from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

        try:
            ZoneInfo(name)
        except (ZoneInfoNotFoundError, ValueError):
            raise ValueError(f"{name!r} is not an IANA time zone such as \"Europe/Stockholm\" or \"UTC\"") from None
        return name

    @property
    def enabled(self) -> bool:
        return self.sessions > 1


def _list_bodies(schema: dict) -> None:
    from babblelab.bodies.registry import BODIES

    schema["enum"] = list(BODIES)


class BodyConfig(_Strict):
    """Which body plays the study's expressions and babbles, and which one the screen shows (docs/bodies.md)."""

    # The names come from babblelab.bodies.registry, the one place that knows the bodies: a new
    # body there is a valid name here without a second list.

    name: str = Field(
        "browser", json_schema_extra=_list_bodies,
        description="The body: browser (the screen only), reachy-mini (a Reachy Mini on the table plays each "
                    "expression and says each babble as the screen shows it) or reachy2 (a Reachy 2, not yet "
                    "tried on a robot; it needs an address). `serve --body` overrides it for every study the "
                    "server runs.")
    address: str | None = Field(
        None, max_length=300,
        description="Where the robot's daemon answers: HOST, HOST:PORT (port 8000 for a Reachy Mini, 50051 for "
                    "a Reachy 2's SDK server if left out) or unix:PATH (a Mini only); left out, a Mini at "
                    "127.0.0.1:8000. Only for a robot.")
    view: ViewName | None = Field(
        None,
        description="What the participant's screen draws: reachy (the full Reachy humanoid) or reachy-mini "
                    "(the Reachy Mini, playing the same retargeted motions as the robot on the table). Left out: "
                    "the body itself (reachy-mini for reachy-mini, else reachy). An online study shows the Mini "
                    "with name = \"browser\" and view = \"reachy-mini\". `serve --body` does not change it.")

    @field_validator("name")
    @classmethod
    def _check_name(cls, name):
        from babblelab.bodies.registry import BODIES

        if name not in BODIES:
            raise ValueError(f"unknown body {name!r}; bodies are {', '.join(BODIES)}")
        return name

    @field_validator("address")
    @classmethod
    def _check_address(cls, address, info: ValidationInfo):
        name = info.data.get("name")
        if address is None or name is None:  # a bad name is reported on its own
            return address
        if name == "browser":
            raise ValueError("the browser body has no address (it is only for a robot)")
        from babblelab.bodies.registry import parse_body_spec

        try:
            parse_body_spec(f"{name}={address}")
        except UserError as error:
            raise ValueError(str(error)) from None
        return address

    @model_validator(mode="after")
    def _check_reachable(self):
        """A robot that cannot be found without an address (a Reachy 2) is refused here, not at serve time."""
        if self.name != "browser" and self.address is None:
            from babblelab.bodies.registry import parse_body_spec

            try:
                parse_body_spec(self.spec)
            except UserError as error:
                raise ValueError(str(error)) from None
        return self

    @property
    def spec(self) -> str:
        """As `serve --body` takes it: ``reachy-mini=HOST:PORT``."""
        return self.name if self.address is None else f"{self.name}={self.address}"

    @property
    def shown_as(self) -> ViewName:
        return self.view or view_of(self.name)


class Study(_Strict):
    """Keys written at the top of the file, before any [table]."""

    # Rules between sections (objects vs needs, a differential DOT mapping) live in
    # babblelab.study.checks rather than in validators here, so every problem is reported at once.

    slug: str = Field("demo", pattern=r"^[a-z0-9][a-z0-9-]{0,63}$",
                      description="The study's short name in links and data; a changed file with the same slug "
                                  "becomes a new version (`babblelab study update`).")
    title: str = Field("BabbleLab demo study", min_length=1, max_length=300, description="Title shown to researchers.")
    language: str = Field(
        i18n.SOURCE_LANGUAGE,
        description="Language of everything the participant reads: one with a catalogue in src/babblelab/i18n/ "
                    "(en, fr, sv; docs/languages.md).",
    )
    seed: int = Field(0, ge=0, lt=2**63, description="Root seed; every session's seed is derived from it.")
    needs: tuple[NeedName, ...] = Field(NEEDS, min_length=1, max_length=8,
                                        description="The robot's needs, 1 to 8 distinct names.")
    objects: tuple[ObjectSpec, ...] = Field(default_factory=_default_objects, min_length=1, max_length=9,
                                            description="The objects a caregiver can give ([[objects]] tables).")
    vocabulary: VocabularySpec = Field(default_factory=VocabularySpec, description="The robot's words.")
    policy: PolicySpec = Field(default_factory=PolicySpec, description="The robot's word-choice policy.")
    motivation: MotivationSpec = Field(default_factory=MotivationSpec, description="Homeostatic needs and drive.")
    reward: RewardSpec = Field(default_factory=RewardSpec, description="How the robot codes and judges its reward.")
    feedback: FeedbackSpec = Field(default_factory=FeedbackSpec, description="The robot's positive feedback.")
    conditions: tuple[Condition, ...] = Field(default_factory=_default_conditions, min_length=1,
                                              description="The study's conditions ([[conditions]] tables).")
    allocation: AllocationSpec = Field(default_factory=AllocationSpec, description="Assignment to conditions.")
    end: EndRule = Field(default_factory=EndRule, description="When a session ends.")
    perception: PerceptionSpec = Field(default_factory=PerceptionSpec, description="The robot's visual perception.")
    texts: TextsSpec = Field(default_factory=TextsSpec, description="Texts participants read.")
    questionnaires: QuestionnairesSpec = Field(default_factory=QuestionnairesSpec,
                                               description="Questionnaires after the session.")
    ui: UISpec = Field(default_factory=UISpec, description="The participant app.")
    dataset: DatasetSpec = Field(default_factory=DatasetSpec,
                                 description="Metadata of the exported dataset (Psych-DS dataset_description.json).")
    recruitment: RecruitmentSpec = Field(
        default_factory=RecruitmentSpec,
        description="A recruitment panel (Prolific, SONA, any other): how its links are read and "
                    "where finished participants return (docs/recruitment.md).")
    programme: ProgrammeSpec = Field(
        default_factory=ProgrammeSpec,
        description="A training programme of several sessions per participant over days or weeks "
                    "(docs/programme.md).")
    body: BodyConfig = Field(
        default_factory=BodyConfig,
        description="The robot body that plays the study's expressions, and the body the screen shows "
                    "(docs/bodies.md).")

    @field_validator("language")
    @classmethod
    def _check_language(cls, language):
        if language not in i18n.languages():
            raise ValueError(f"no catalogue for {language!r}; languages are {', '.join(i18n.languages())}")
        return language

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

    def panel(self) -> RecruitmentSpec | None:
        """The recruitment panel, or None for a study whose links carry no panel id."""
        return None if self.recruitment.provider == "none" else self.recruitment

    def messages(self) -> dict[str, str]:
        """Every text this study's participants read: its language's catalogue, then its own wording."""
        own = self.texts.rewordings(self.language)
        for shorthand, key in _TEXT_SHORTHANDS.items():
            if getattr(self.texts, shorthand) is not None:
                own[key] = getattr(self.texts, shorthand)
        text = i18n.messages(self.language, own)
        objects = _either([self.object_in_sentence(o, text) for o in self.objects], text)
        text["instructions.text"] = i18n.fill(text["instructions.text"], needs=_needs_listed(self.needs, text),
                                              objects=objects)
        return text

    def object_label(self, obj: ObjectSpec, messages: dict[str, str]) -> str:
        return obj.label or messages[f"object.{obj.id}"]

    def object_in_sentence(self, obj: ObjectSpec, messages: dict[str, str]) -> str:
        """The object as a sentence names it ("the cookie", "le biscuit", "kakan")."""
        if obj.label is None and f"object_the.{obj.id}" in messages:
            return messages[f"object_the.{obj.id}"]
        label = self.object_label(obj, messages)
        return i18n.fill(messages["object_the.other"], object=label[:1].lower() + label[1:])

    def instructions(self) -> str:
        """The instructions text: the study's own, else the catalogue's, naming its needs and objects."""
        return self.messages()["instructions.text"]

    def fingerprint(self) -> str:
        """Short hash of the full config, stored with every session and checked on replay.

        Keys added since the 0.1.0 release are left out while at their defaults, so a config
        of that release keeps the fingerprint its stored sessions carry (``_KEYS_0_1_0``).
        """
        text = json.dumps(_fingerprint_compatible(self, self.model_dump(mode="json")), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def with_overrides(self, **changes) -> Study:
        """A copy with nested changes, re-validated (``policy={"name": "greedy"}``)."""
        data = self.model_dump(mode="python", exclude_unset=True)
        for key, value in changes.items():
            if isinstance(value, dict) and isinstance(data.get(key), dict):
                data[key] = {**data[key], **value}
            else:
                data[key] = value
        return _validate(data, source="override")


# The fixed instructions of 0.1.0; the default is now written from the study, and equals this for the default objects.
_INSTRUCTIONS_0_1_0 = (
    "The robot has needs: it can be hungry, thirsty or curious. When it says a word, give it the "
    "object you think it wants: the cookie, the drink or the teddy bear. Try to remember which "
    "word means which object."
)


# The defaults of 0.1.0 now taken from the catalogue: for the fingerprint only.
_TEXTS_0_1_0 = {
    "consent": (
        "You are invited to take part in a study on how people and robots learn from each other. "
        "You will give a small robot objects when it asks for something. It takes about 10 minutes. "
        "Taking part is voluntary and you may stop at any time. We store your answers under a pseudonym."
    ),
    "instructions": _INSTRUCTIONS_0_1_0,
    "debrief": "Thank you for taking part. The robot learned its words with your help.",
}
_LABELS_0_1_0 = {"cookie": "Cookie", "drink": "Drink", "teddy": "Teddy bear"}


# Every key of each table in release 0.1.0. Keys added since are left out of the fingerprint
# while they hold their default, so a config of that release keeps the fingerprint its stored
# sessions carry (replay checks it), and a new key with a backward-compatible default needs no change here.
_KEYS_0_1_0 = {
    "Study": {"slug", "title", "seed", "needs", "objects", "vocabulary", "policy", "motivation", "feedback",
              "conditions", "allocation", "end", "perception", "texts", "questionnaires", "ui"},
    "ObjectSpec": {"id", "label", "key", "satisfies"},
    "VocabularySpec": {"size", "seed", "words"},
    "PolicySpec": {"name", "alpha", "epsilon", "temperature", "ucb_c"},
    "MotivationSpec": {"decay", "noise", "threshold", "initial_low", "initial_high", "satiation", "max_ticks"},
    "FeedbackSpec": {"dot"},
    "Condition": {"name", "feedback", "policy"},
    "AllocationSpec": {"method", "block_size"},
    "EndRule": {"rule", "criterion", "window", "min_iterations", "max_iterations", "fulfilled_times"},
    "PerceptionSpec": {"kind", "params"},
    "TextsSpec": {"consent", "instructions", "debrief"},
    "QuestionnairesSpec": {"sam", "likert", "godspeed", "comments"},
    "UISpec": {"caption"},
}


def _fingerprint_compatible(model: BaseModel, dumped: dict) -> dict:
    """``dumped`` (the model's JSON dump) without the keys 0.1.0 did not have, where they hold their default."""
    known = _KEYS_0_1_0.get(type(model).__name__)
    for name, info in type(model).model_fields.items():
        value = getattr(model, name)
        if known is not None and name not in known and value == info.get_default(call_default_factory=True):
            dumped.pop(name, None)
        elif isinstance(value, BaseModel):
            _fingerprint_compatible(value, dumped[name])
        elif isinstance(value, tuple) and value and isinstance(value[0], BaseModel):
            for item, item_dumped in zip(value, dumped[name]):
                _fingerprint_compatible(item, item_dumped)
    if isinstance(model, TextsSpec):  # 0.1.0's fixed defaults, now the catalogue's
        for shorthand, text in _TEXTS_0_1_0.items():
            if dumped.get(shorthand) is None:
                dumped[shorthand] = text
    if isinstance(model, ObjectSpec) and dumped.get("label") is None:
        dumped["label"] = _LABELS_0_1_0[model.id]
    return dumped


def _either(items: list[str], text: dict[str, str]) -> str:
    """"a, b or c" in the study's language."""
    if len(items) == 1:
        return items[0]
    return i18n.fill(text["list.or"], items=text["list.separator"].join(items[:-1]), last=items[-1])


def _needs_listed(needs: tuple[str, ...], text: dict[str, str]) -> str:
    return _either([text.get(f"need.{n}") or i18n.fill(text["need.other"], need=n.replace("_", " ")) for n in needs], text)


def _validate(data: dict, source: str) -> Study:
    from babblelab.study.validate import check_data

    report = check_data(data, source)
    if not report.ok:
        raise StudyError(report.message())
    return report.study


def parse_study(text: str, source: str = "study", base_dir: Path | None = None) -> Study:
    """A study from TOML text; every problem is named in one StudyError. ``base_dir`` also checks pictures."""
    from babblelab.study.validate import check_text

    report = check_text(text, source, base_dir)
    if not report.ok:
        raise StudyError(report.message())
    return report.study


def load_study(path: str | Path) -> Study:
    from babblelab.study.validate import check_file

    report = check_file(path)
    if not report.ok:
        raise StudyError(report.message())
    return report.study


def study_json_schema() -> dict:
    """The JSON Schema of a study file (its TOML read as JSON)."""
    schema = Study.model_json_schema()
    return {**schema, "$schema": "https://json-schema.org/draft/2020-12/schema", "title": "BabbleLab study file"}


def default_study() -> Study:
    return Study()
