"""SIFT perception inside the trial loop: same learning engine, real images."""

import io

import numpy as np
import pytest
from PIL import Image

from babblelab.caregivers import load_caregiver
from babblelab.images.render import rendered_view
from babblelab.session import ImageRejected, Session
from babblelab.simulate.run import simulate, summary
from babblelab.study import default_study


def _png(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(array).save(buffer, format="PNG")
    return buffer.getvalue()


def test_sift_robot_converges_like_the_symbolic_one_with_the_oracle():
    study = default_study()
    fractions = {}
    for perception in ("symbolic", "sift"):
        result = summary(simulate(study, "oracle", ["dot"], 12, seed=5, perception=perception))
        assert result["perception"] == perception
        fractions[perception] = result["conditions"]["dot"]["converged_fraction"]
    assert abs(fractions["sift"] - fractions["symbolic"]) <= 0.10


def test_sift_stimulus_comes_from_what_the_robot_has_learned():
    session = Session.start(default_study(), "dot", seed=2, session_index=0, perception="sift")
    before = session.robot.perceiver.stimulus().copy()
    for _ in range(8):
        need = session.events[-2].data["need"]
        session.give({"hunger": "cookie", "thirst": "drink", "curiosity": "teddy"}[need])
        if session.ended:
            break
    after = session.robot.perceiver.stimulus()
    assert after.sum() > before.sum()


@pytest.mark.parametrize("data, message", [
    (b"", "empty"),
    (b"this is a text file renamed to .png\n", "not"),
])
def test_bad_images_are_rejected_and_change_nothing(data, message):
    session = Session.start(default_study(), "dot", seed=3, session_index=1, perception="sift")
    before = (list(session.events), session.robot_digest(), session.prompt)
    with pytest.raises(ImageRejected) as caught:
        session.give("cookie", session.prompt.iteration, image=data)
    assert message in str(caught.value).lower()
    assert (session.events, session.robot_digest(), session.prompt) == before


def test_a_huge_declared_image_is_rejected_from_its_header_and_changes_nothing():
    # A real PNG header that declares 20000 × 20000 pixels, with no pixel data to back it.
    import struct
    import zlib

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    header = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 20000, 20000, 8, 2, 0, 0, 0))
    session = Session.start(default_study(), "nondot", seed=3, session_index=2, perception="sift")
    before = (list(session.events), session.robot_digest())
    with pytest.raises(ImageRejected, match="too large"):
        session.give("drink", image=header + chunk(b"IEND", b""))
    assert (session.events, session.robot_digest()) == before


def test_camera_images_are_what_the_sift_robot_learns_from_and_replay_rebuilds_it():
    study = default_study()
    live = Session.start(study, "dot", seed=4, session_index=0, perception="sift")
    for k in range(4):
        need = live.events[-2].data["need"]
        obj = {"hunger": "cookie", "thirst": "drink", "curiosity": "teddy"}[need]
        live.give(obj, image=_png(rendered_view(obj, 100 + k)))
    views = [e.data["view"] for e in live.events if e.type == "object_given"]
    assert all(v["kind"] == "image" for v in views)
    replayed = Session.replay(study, [e.to_dict() for e in live.events], images=live.images)
    assert replayed.robot_digest() == live.robot_digest()


def test_a_sift_session_in_a_batch_equals_the_same_session_alone():
    from babblelab.simulate.batch import run_batch
    from babblelab.simulate.stepwise import drive_session

    study = default_study()
    batch = run_batch(study, "dot", load_caregiver("exclusion"), 3, np.arange(4), perception="sift")
    alone = drive_session(study, "dot", load_caregiver("exclusion"), 3, 2, perception="sift")
    assert batch.events(2) == alone.events
    assert alone.events[3].data["view"]["kind"] == "rendered"
