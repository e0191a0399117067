"""Typed request and response bodies of the participant and admin APIs.

The field names are the contract with the web app (docs/api.md); change them there first.
"""

from __future__ import annotations

from datetime import date, datetime
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    StrictInt,
    StringConstraints,
    ValidationError,
    create_model,
    field_validator,
)

from babblelab.bodies.views import ViewName
from babblelab.mind.feedback import Expression
from babblelab.server.edge import refuse_nul
from babblelab.session.session import RATING_HIGH, RATING_LOW
from babblelab.study.godspeed import GODSPEED_ITEMS

# Strict: a JSON integer only. true, "5" and 2.0 are refused, not coerced to 1, 5 and 2.
Score = Annotated[StrictInt, Field(ge=RATING_LOW, le=RATING_HIGH,
                                   description=f"{RATING_LOW} to {RATING_HIGH} (a JSON integer)")]
# Every text a client sends: a NUL byte is a 422 naming the field (PostgreSQL cannot store one).
Text = Annotated[str, AfterValidator(refuse_nul)]


class _Body(BaseModel):
    # Unknown keys are refused: a misspelt field must be a 422, not silently ignored.
    model_config = ConfigDict(extra="forbid")


# Participant API -------------------------------------------------------------------------------

# Printable text only: what a panel puts in a link, never control characters.
PanelText = Annotated[str, StringConstraints(min_length=1, max_length=200, pattern=r"^[^\x00-\x1f\x7f]+$")]
ParamName = Annotated[str, StringConstraints(pattern=r"^[A-Za-z0-9_.-]{1,64}$")]


class JoinRequest(_Body):
    invite: Text | None = Field(None, max_length=200, description="Code of a personal link created by an admin.")
    external_id: PanelText | None = Field(
        None, description="The recruitment panel's participant id (the study's recruitment.id_param, "
                          "e.g. Prolific's PROLIFIC_PID). Stored, never sent back to a participant.")
    params: dict[ParamName, PanelText] = Field(
        default_factory=dict, max_length=20,
        description="Other URL parameters the study keeps (recruitment.keep_params), e.g. STUDY_ID.")
    preview: Text | None = Field(None, max_length=200, description="Token of an admin-made preview link.")


class RecruitmentInfo(BaseModel):
    provider: str
    id_param: str = Field(description="URL parameter of the app link that holds the panel's participant id.")
    keep_params: list[str] = Field(description="Other URL parameters to pass to join.")


class StudyEntry(BaseModel):
    slug: str
    title: str
    recruitment: RecruitmentInfo | None = Field(description="null when the study recruits from no panel.")


class ProgrammeInfo(BaseModel):
    """Where a participant stands in a training programme (the study's [programme])."""

    session: int = Field(description="The programme session this is (or, between sessions, the next one), from 1.")
    of: int = Field(description="Sessions in the programme.")
    status: Literal["not_yet", "due", "late", "done", "missed"] = Field(
        description="This session's status: not_yet (come back on next_due), due (today), late (after its day, "
                    "within its window), done, missed (its window closed).")
    due: date = Field(description="The day this session is (or was) due, in the programme's time zone.")
    next_due: date | None = Field(description="The day of the participant's next visit; null when none is left.")
    calendar_url: str | None = Field(
        None, description="The participant's calendar (iCalendar) with every planned session; needs the session token.")
    language: str = Field(description="The study's language, for a screen shown without a session (between sessions).")


class JoinResponse(BaseModel):
    session_token: str | None = Field(
        description="Bearer token of the new session (≥128 bits); keep it secret. null when a programme "
                    "participant comes back before their next session is due, or after the programme: nothing "
                    "was opened, and programme says when to come back.")
    session_id: str | None
    programme: ProgrammeInfo | None = Field(None, description="Set for a participant of a training programme.")
    condition_hidden: Literal[True] = Field(True, description="The condition is never sent to the participant.")


class ObjectInfo(BaseModel):
    id: str
    label: str
    in_sentence: str = Field(description="The object as a sentence names it, e.g. \"the cookie\".")
    key: str = Field(description="Keyboard key that gives this object.")
    image_url: str | None = Field(None, description="The study's own picture of the object (PNG or JPEG), if any.")


class LikertItem(BaseModel):
    id: str
    text: str


class GodspeedSeriesInfo(BaseModel):
    id: str
    name: str
    prompt: str = Field(description="What the participant rates in this series (a heading for its items).")


class GodspeedItemInfo(BaseModel):
    id: str
    series: str = Field(description="Id of the item's series.")
    left: str = Field(description="Anchor of score 1.")
    right: str = Field(description="Anchor of score 5.")


class QuestionnaireFlags(BaseModel):
    sam: bool
    likert: bool
    godspeed: bool
    comments: bool


class StudyInfo(BaseModel):
    slug: str
    title: str
    language: str = Field(description="Language of every text here (the page's <html lang>).")
    messages: dict[str, str] = Field(
        description="Every catalogue text in the study's language, with the study's own wording applied (docs/languages.md).")
    max_rounds: int = Field(description="The most trials the session can have.")
    rounds_fixed: bool = Field(description="True when the session always has max_rounds trials (end rule max_iterations).")
    consent_text: str
    instructions_text: str
    debrief_text: str
    caption: bool = Field(description="Show the babbled word as a caption.")
    outcome_text: bool = Field(description="Write \"The robot is happy/sad\" after each object.")
    objects: list[ObjectInfo]
    questionnaires: QuestionnaireFlags
    likert_items: list[LikertItem]
    godspeed_series: list[GodspeedSeriesInfo] = Field(description="Empty unless the study asks Godspeed.")
    godspeed_items: list[GodspeedItemInfo] = Field(description="Empty unless the study asks Godspeed; in order.")
    body_view: ViewName = Field(
        description="The body the stage draws (the study's [body] view); its expressions are at /api/views/{body_view}.")


class KeyframeOut(BaseModel):
    t: float = Field(description="Seconds from the start of the expression.")
    joints: dict[str, float] = Field(description="Joint angles in degrees; a joint left out holds its previous value.")


class GestureOut(BaseModel):
    name: str
    duration: float = Field(description="Seconds.")
    keyframes: list[KeyframeOut] = Field(description="The first (t = 0) names every joint the expression moves.")


class BodyView(BaseModel):
    """How a body the screen can draw plays the four expressions: the keyframes of its retargeting file,
    which are the ones the body plays on the table."""

    view: ViewName
    body: str = Field(description="The body whose retargeted expressions these are (browser: the shared files).")
    limits: dict[str, list[float]] = Field(description="Each joint's [low, high] degrees.")
    expressions: dict[str, GestureOut] = Field(description="sad, happy_arms, head_nod and antenna_wag.")


def _spoken_by_robot() -> Any:
    return Field(False, description="A robot body says this word on its own speaker (serve --body, or the "
                                    "study's [body]): the page plays it only when asked again.")


class Prompt(BaseModel):
    iteration: int = Field(description="Trial number, from 1.")
    word: str
    audio_url: str
    spoken_by_robot: bool = _spoken_by_robot()


class GiveResponse(BaseModel):
    iteration: int
    reward: Literal[1, -1] = Field(description="+1 when the object satisfied the robot's need, else -1.")
    expression: Expression
    sound_url: str
    next: Prompt | None = Field(description="The next prompt, or null when the session has ended.")
    ended: bool


class ProbePrompt(BaseModel):
    """A retention probe: the robot says a word and takes the object without any reaction."""

    probe: int = Field(description="Probe number in this session, from 1.")
    of: int = Field(description="How many probes the session opens with.")
    word: str
    audio_url: str
    spoken_by_robot: bool = _spoken_by_robot()


class ProbeResponse(BaseModel):
    """The reply to a probe's object: no reward and no expression (the participant is not told)."""

    probe: int
    next_probe: ProbePrompt | None = Field(description="The next probe, or null after the last one.")
    next: Prompt | None = Field(description="The first training trial's prompt once the last probe is answered.")


class SessionState(BaseModel):
    session_id: str
    study: StudyInfo
    consented: bool
    phase: Literal["probe", "trial", "questionnaire", "done"] = Field(
        description="probe: a retention probe waits (a programme's later session opens with them), then trial.")
    iteration: int = Field(description="The pending iteration, or the last one once the trials have ended (0 before any).")
    prompt: Prompt | None
    last_outcome: GiveResponse | None
    completion_code: str | None = Field(description="Shown once the phase is done.")
    completion_url: str | None = Field(
        None, description="Where to send the participant back to (the study's recruitment.completion_url, "
                          "filled in) once the phase is done; null without one.")
    preview: bool = Field(False, description="A pilot session (preview link or pilot invite): show PREVIEW.")
    programme: ProgrammeInfo | None = Field(None, description="Set when the session is part of a training programme.")
    probe: ProbePrompt | None = Field(None, description="The retention probe waiting for an object (phase probe).")


class ConsentRequest(_Body):
    pass


class GiveRequest(_Body):
    iteration: int = Field(ge=-(2**31), le=2**31 - 1, description="The pending prompt's iteration.")
    object: Text = Field(min_length=1, max_length=64, description="Id of the object given.")
    image: Text | None = Field(None, description="Optional base64 PNG (or a data: URL) of the robot's view.")
    reaction_time_ms: float | None = Field(
        None, ge=0, le=86_400_000,
        description="Optional client-measured time from the prompt to the choice (ms).",
    )


class ProbeRequest(_Body):
    probe: int = Field(ge=1, le=1000, description="The waiting probe's number.")
    object: Text = Field(min_length=1, max_length=64, description="Id of the object given.")
    reaction_time_ms: float | None = Field(
        None, ge=0, le=86_400_000, description="Optional client-measured time from the word to the choice (ms).")


class SamAnswers(_Body):
    valence: Score
    arousal: Score
    dominance: Score


class LikertAnswers(_Body):
    reaction_wanted: Score
    visual_wanted: Score
    audible_wanted: Score
    response_unwanted: Score
    appearance: Score


# One required field per item, built from the item data so the two cannot drift apart.
GodspeedAnswers: type[_Body] = create_model(  # type: ignore[call-overload]  # fields from item data
    "GodspeedAnswers", __base__=_Body,
    **{item.id: (Score, Field(description=f"{item.left} (1) to {item.right} (5)")) for item in GODSPEED_ITEMS},
)


class QuestionnaireRequest(_Body):
    sam: SamAnswers | None = Field(None, description="Self-Assessment Manikin (required when the study asks it).")
    likert: LikertAnswers | None = Field(None, description="The five items of the paper's Table 1 (required when asked).")
    godspeed: GodspeedAnswers | None = Field(None, description="Every Godspeed item (required when asked).")
    comments: Text = Field("", max_length=5000)

    @field_validator("sam", "likert", "godspeed", mode="wrap")
    @classmethod
    def _defer_section_errors(cls, value: Any, handler: Any) -> Any:
        """An object that does not fit its section is kept as given: whether the study asks that
        section at all is known only with the session, and "this study does not ask it" is the
        answer that helps then (the service validates asked sections with SECTION_MODELS)."""
        try:
            return handler(value)
        except ValidationError:
            if isinstance(value, dict):
                return value
            raise


SECTION_MODELS: dict[str, type[BaseModel]] = {"sam": SamAnswers, "likert": LikertAnswers, "godspeed": GodspeedAnswers}


class ErrorResponse(BaseModel):
    detail: str


# Admin API -------------------------------------------------------------------------------------

class LoginRequest(_Body):
    username: Text = Field(min_length=1, max_length=100)
    password: Text = Field(min_length=1, max_length=1000)


class LoginResponse(BaseModel):
    token: str
    token_type: Literal["bearer"] = "bearer"
    expires_at: datetime


class StudySummary(BaseModel):
    slug: str
    title: str
    created_at: datetime
    conditions: list[str]
    sessions: int
    ended: int
    pilot: int


class ParticipantAdherenceOut(BaseModel):
    participant: str
    pilot: bool
    planned: int
    done: int = Field(description="Sessions done within their window.")
    done_late: int = Field(description="Of those, the ones done after their due day.")
    missed: int = Field(description="Sessions whose window closed before they were done.")
    pending: int
    adherence: float | None = Field(description="done / (done + missed); null before either.")
    current_session: int | None = Field(description="The session the participant is on; null when the programme is over.")
    current_status: str | None
    next_due: date | None


class ProgrammeAdherence(BaseModel):
    study: str
    sessions: int
    adherence: float | None = Field(description="The programme's: sessions done among done and missed, over everyone.")
    participants: list[ParticipantAdherenceOut]


class SessionSummary(BaseModel):
    session_id: str
    participant: str
    condition: str
    pilot: bool
    status: str
    session_index: int
    iterations: int
    completion_code: str | None = Field(description="The code the participant was shown (check a panel submission).")
    created_at: datetime
    ended_at: datetime | None


class EventOut(BaseModel):
    seq: int
    type: str
    data: dict[str, Any]
    at: datetime


class SessionDetail(SessionSummary):
    study: str
    seed: int
    events: list[EventOut]
    robot: dict[str, Any] = Field(description="Replayed robot state (Session.snapshot()).")
    robot_digest: str


class InviteRequest(_Body):
    count: int = Field(1, ge=1, le=500)
    label: Text = Field("", max_length=200)
    pilot: bool = False
    email: Text | None = Field(
        None, max_length=320,
        description="A programme participant's e-mail address, for session reminders only (with count 1). "
                    "Kept apart from the research data, never exported, deleted on withdrawal and when the "
                    "programme is over.")


class InviteOut(BaseModel):
    participant: str
    code: str = Field(description="Shown only now; only its hash is stored.")
    join_url: str


class InviteResponse(BaseModel):
    invites: list[InviteOut]


class PreviewRequest(_Body):
    hours: float = Field(168, ge=1 / 60, le=90 * 24, description="How long the link stays valid (default 7 days).")


class PreviewResponse(BaseModel):
    url: str = Field(description="The preview link: joins as a pilot session, marked PREVIEW, kept out of the export.")
    token: str
    expires_at: datetime


class WithdrawRequest(_Body):
    participant: Text | None = Field(None, min_length=1, max_length=40, description="The pseudonym, P-….")
    external_id: PanelText | None = Field(None, description="Or the recruitment panel's id for the person.")


class WithdrawalOut(BaseModel):
    participant: str
    pilot: bool
    sessions: int = Field(description="Sessions deleted.")
    events: int = Field(description="Events (trials, answers) deleted.")
    withdrawn_by: str
    withdrawn_at: datetime


# Dashboard API ---------------------------------------------------------------------------------

class DashboardStudy(BaseModel):
    slug: str
    title: str
    created_at: str = Field(description="ISO 8601 time the study was created.")
    conditions: list[str]
    sessions: int = Field(description="Every session, pilot ones included.")
    pilot: int
    finished: int = Field(description="Sessions whose trials are over (a session_ended event).")
    running: int = Field(description="sessions − finished.")


class DashboardSession(BaseModel):
    session_id: str
    participant: str
    condition: str
    feedback: str | None = Field(description="The condition's feedback kind (dot, nondot, common).")
    pilot: bool
    status: str
    finished: bool = Field(description="The trials are over (a session_ended event), whatever the status says.")
    iteration: int = Field(description="Answered trials.")
    completion_code: str | None = Field(description="The code the participant was shown at the end.")
    created_at: str
    ended_at: str | None


class DashboardSessions(BaseModel):
    study: str
    title: str
    programme_sessions: int = Field(description="Sessions per participant of the study's training programme; 1 for a one-off study.")
    sessions: list[DashboardSession]


class LivePrompt(BaseModel):
    iteration: int
    word: str
    need: str | None = Field(description="The need the robot expressed for this prompt.")


class LiveTrial(BaseModel):
    iteration: int
    need: str
    word: str
    object: str
    reward: int
    expression: Expression


class LiveView(BaseModel):
    session_id: str
    participant: str
    condition: str
    pilot: bool
    status: str
    study: str
    needs: list[str]
    vocabulary: list[str]
    levels: list[float] = Field(description="Homeostatic level of each need, in needs' order.")
    q: list[list[float]] = Field(description="Q values: rows are needs, columns the vocabulary.")
    mar: list[float]
    rewards: list[int]
    iteration: int
    prompt: LivePrompt | None
    ended: bool
    end_reason: str | None
    policy: str
    perception: str
    expressions: list[LiveTrial] = Field(description="The last finished trials, newest first.")
    last_event_id: int = Field(description="The newest event this view was built from.")


class SamStat(BaseModel):
    n: int
    mean: float | None
    sd: float | None
    se: float | None


class CurvePoints(BaseModel):
    iteration: list[int]
    mean: list[float | None]
    sd: list[float | None]
    ci95_low: list[float | None]
    ci95_high: list[float | None]


class CarriedCurve(CurvePoints):
    """Over every session, each ended one's last MAR carried forward."""

    n_ended: list[int] = Field(description="Sessions already ended at each iteration.")


class MarCurve(CurvePoints):
    """Over the sessions still running at each iteration."""

    label: str
    n_running: list[int]
    carried: CarriedCurve


class StudyPlots(BaseModel):
    study: str
    include_pilot: bool
    last_event_id: int
    running_excluded: int = Field(description="Sessions still running, left out of the plots.")
    sessions: int
    fig3: dict[str, MarCurve] = Field(description="Fig. 3: MAR curves per condition.")
    fig4: dict[str, dict[str, SamStat]] = Field(description="Group (condition or pooled) → SAM dimension → summary.")
