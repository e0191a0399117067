"""The SiftPerceiver as the engine calls it: real renders, real SIFT, the real default study."""

import re

import numpy as np
import pytest

from babblelab.images.render import rendered_view
from babblelab.mind.perception.features import sift_descriptors
from babblelab.mind.perception.sift import SiftPerceiver
from babblelab.study.config import default_study

STUDY = default_study()
NEEDS = list(STUDY.needs)


def ris_for(object_index: int) -> np.ndarray:
    """The homeostatic change an object causes: +1 on the need it satisfies."""
    ris = np.zeros(len(NEEDS))
    ris[NEEDS.index(STUDY.objects[object_index].satisfies)] = 1.0
    return ris


def hand_over(robot: SiftPerceiver, rows, objects, seed_base: int) -> np.ndarray:
    views = [rendered_view(STUDY.objects[o].id, seed_base + i) for i, o in enumerate(objects)]
    return robot.observe(np.asarray(rows), np.asarray(objects), views, np.stack([ris_for(o) for o in objects]))


def test_blank_frame_gives_no_descriptors_and_teaches_nothing():
    blank = np.full((256, 256, 3), 128, np.uint8)
    assert sift_descriptors(blank).shape == (0, 128)
    robot = SiftPerceiver(STUDY, np.array([0]), seed=1)
    before = robot.state_digest()
    predicted = robot.observe(np.array([0, 0]), np.array([0, 1]), [blank, None], np.stack([ris_for(0), ris_for(1)]))
    assert predicted.tolist() == [-1, -1]
    assert robot.state_digest() == before


def test_replaying_the_same_observations_rebuilds_identical_state():
    first, replay = (SiftPerceiver(STUDY, np.array([3, 4]), seed=9) for _ in range(2))
    assert first.state_digest() == replay.state_digest()
    for robot in (first, replay):
        hand_over(robot, [0, 1, 0], [0, 2, 1], seed_base=100)
        hand_over(robot, [1], [0], seed_base=200)
    assert first.state_digest() == replay.state_digest()
    different = SiftPerceiver(STUDY, np.array([3, 4]), seed=9)
    hand_over(different, [0, 1, 0], [1, 2, 0], seed_base=100)  # another order of objects
    assert different.state_digest() != first.state_digest()


def test_sessions_learn_independently():
    pair = SiftPerceiver(STUDY, np.array([5, 6]), seed=2)
    alone = SiftPerceiver(STUDY, np.array([5]), seed=2)
    untouched = pair.state()["weights"][1].copy()
    hand_over(pair, [0, 0], [0, 1], seed_base=300)
    hand_over(alone, [0, 0], [0, 1], seed_base=300)
    assert np.array_equal(pair.state()["weights"][0], alone.state()["weights"][0])
    assert np.array_equal(pair.state()["codebooks"][0], alone.state()["codebooks"][0])
    assert np.array_equal(pair.state()["weights"][1], untouched)


def test_learning_raises_stimulus_and_predicts_the_need():
    robot = SiftPerceiver(STUDY, np.array([0]), seed=4)
    before = robot.stimulus()
    assert before.shape == (1, len(NEEDS))
    objects = [k % 3 for k in range(24)]
    hand_over(robot, [0] * len(objects), objects, seed_base=1000)
    after = robot.stimulus()
    assert np.all((after >= 0) & (after <= 1))
    assert after.sum() > before.sum() + 0.5  # the table's three objects now promise their needs
    predicted = robot.classify(np.zeros(6, np.int64), [rendered_view(STUDY.objects[k % 3].id, 5000 + k)
                                                        for k in range(6)])
    truth = [NEEDS.index(STUDY.objects[k % 3].satisfies) for k in range(6)]
    assert np.mean(predicted == np.array(truth)) >= 0.5


def test_snapshot_round_trip_restores_the_digest():
    robot = SiftPerceiver(STUDY, np.array([1]), seed=3)
    hand_over(robot, [0, 0], [2, 0], seed_base=40)
    restored = SiftPerceiver(STUDY, np.array([1]), seed=3)
    restored.load_state(robot.state())
    assert restored.state_digest() == robot.state_digest()
    assert np.allclose(restored.stimulus(), robot.stimulus())


def test_params_come_from_a_flat_mapping_and_bad_keys_are_named():
    import pytest

    from babblelab.mind.perception.sift import PerceptionParams

    params = PerceptionParams.from_mapping({"learning_rate": 0.2, "som.rows": 6, "sift.max_keypoints": 80})
    assert (params.learning_rate, params.som.rows, params.sift.max_keypoints) == (0.2, 6, 80)
    with pytest.raises(ValueError, match=r"'som.radius'"):
        PerceptionParams.from_mapping({"som.radius": 2})
    with pytest.raises(ValueError, match=r"'sift.max_keypoints' must be int"):
        PerceptionParams.from_mapping({"sift.max_keypoints": "many"})


def test_observe_refuses_mismatched_inputs():
    import pytest

    robot = SiftPerceiver(STUDY, np.array([0]), seed=1)
    with pytest.raises(ValueError, match="one object, one view and one RIS row"):
        robot.observe(np.array([0, 0]), np.array([0, 1]), [None], np.stack([ris_for(0), ris_for(1)]))


def test_sessions_starting_at_once_share_one_visual_development():
    """A live study's first joins arrive together; they must wait for one pre-training, not each run one."""
    import threading

    from babblelab.mind.perception.sift import visual_development

    seed = 987_654_321  # not used by any other test, so nothing is cached yet
    results = []
    threads = [threading.Thread(target=lambda: results.append(visual_development(seed))) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(60)
    assert len(results) == 4
    assert all(result is results[0] for result in results)


def test_spatial_layout_and_development_are_checked_parameters():
    import pytest

    from babblelab.mind.perception.sift import ParameterError, PerceptionParams

    assert PerceptionParams.from_mapping({"som.layout": "pyramid"}).som.histogram_size == 5 * 64
    with pytest.raises(ParameterError, match=r"som\.layout must be one of global, centre"):
        PerceptionParams.from_mapping({"som.layout": "spiral"})
    with pytest.raises(ParameterError, match=r"som\.development must be rendered or varied"):
        PerceptionParams.from_mapping({"som.development": "photos"})
    with pytest.raises(ParameterError, match=r"som\.habituation_rate must be between 0 and 1"):
        PerceptionParams.from_mapping({"som.habituation_rate": 2.0})


def _range_cases():
    from babblelab.mind.perception.features import SIFT_RANGES
    from babblelab.mind.perception.sift import PERCEPTION_RANGES
    from babblelab.mind.perception.som import SOM_RANGES

    for prefix, ranges in (("sift.", SIFT_RANGES), ("som.", SOM_RANGES), ("", PERCEPTION_RANGES)):
        for name, allowed in ranges.items():
            yield f"{prefix}{name}", allowed


@pytest.mark.parametrize(("key", "allowed"), list(_range_cases()), ids=[key for key, _ in _range_cases()])
def test_every_perception_parameter_out_of_its_range_is_refused_by_name(key, allowed):
    """Each end of each range: the last value inside is taken, the first outside (and NaN for a
    real number) is a ParameterError naming the key, before any image is seen."""
    from babblelab.mind.perception.sift import ParameterError, PerceptionParams

    default = PerceptionParams()
    group, _, name = key.rpartition(".")
    whole = type(getattr(getattr(default, group) if group else default, name)) is int
    step = 1 if whole else 1e-9 * max(1.0, abs(allowed.high))
    inside = [allowed.high] + ([] if allowed.low_open else [allowed.low])
    outside = [allowed.high + step, allowed.low if allowed.low_open else allowed.low - step]
    if not whole:
        outside.append(float("nan"))
    for value in inside:
        PerceptionParams.from_mapping({key: int(value) if whole else float(value)})
    for value in outside:
        with pytest.raises(ParameterError, match=rf"perception parameter {re.escape(key)} must be .* got "):
            PerceptionParams.from_mapping({key: int(value) if whole else float(value)})


def test_habituation_moves_the_habitual_histogram_and_replays_identically():
    from babblelab.mind.perception.sift import PerceptionParams

    small = {"som.pretrain_views": 12}  # a short visual development: this checks behaviour, not accuracy
    params = PerceptionParams.from_mapping({**small, "som.habituation_rate": 0.2})
    first, replay = (SiftPerceiver(STUDY, np.array([0]), seed=5, params=params) for _ in range(2))
    before = first.state()["baselines"].copy()
    for robot in (first, replay):
        hand_over(robot, [0, 0], [1, 2], seed_base=300)
    assert not np.allclose(first.state()["baselines"], before)
    assert first.state_digest() == replay.state_digest()
    fixed = SiftPerceiver(STUDY, np.array([0]), seed=5, params=PerceptionParams.from_mapping(small))
    hand_over(fixed, [0, 0], [1, 2], seed_base=300)
    assert np.array_equal(fixed.state()["baselines"], before)  # the default does not habituate


def test_colour_histogram_of_plain_frames():
    from babblelab.mind.perception.features import colour_histogram

    grey = np.full((64, 64, 3), 128, np.uint8)
    assert np.allclose(colour_histogram(grey, 8, 0.3), np.eye(9)[8])  # all colourless
    red = np.zeros((64, 64, 3), np.uint8)
    red[..., 0] = 255
    assert np.allclose(colour_histogram(red, 8, 0.3), np.eye(9)[0])  # hue 0, fully saturated
    framed = grey.copy()
    framed[28:36, 28:36] = red[28:36, 28:36]  # red only at the centre, inside the disc
    centre = colour_histogram(framed, 8, 0.3)
    assert 0 < centre[0] < 1 and centre[8] > 0


def test_the_colour_option_is_off_by_default_and_lengthens_vf():
    from babblelab.mind.perception.sift import PerceptionParams

    assert PerceptionParams().colour_bins == 0
    params = PerceptionParams.from_mapping({"colour_bins": 8, "som.pretrain_views": 12})
    robot = SiftPerceiver(STUDY, np.array([0]), seed=1, params=params)
    assert robot.state()["weights"].shape == (1, params.feature_count, len(NEEDS))
    assert params.feature_count == PerceptionParams().feature_count + 9
    predicted = hand_over(robot, [0, 0], [0, 1], seed_base=700)
    assert predicted.shape == (2,) and robot.stimulus().shape == (1, len(NEEDS))


def test_the_fovea_fades_contrast_away_from_the_centre_and_keeps_the_mean():
    from babblelab.mind.perception.features import foveated

    checks = ((np.indices((96, 96)).sum(axis=0) // 8) % 2 * 200 + 20).astype(np.uint8)  # mean grey 120
    seen = foveated(checks, 0.3)
    contrast = np.abs(seen.astype(float) - 120)
    assert contrast[44:52, 44:52].min() >= 95  # the middle keeps nearly all of its ±100
    assert contrast[:4, :4].max() <= 60  # a corner, 0.7 frame-widths out: exp(-0.49 / 0.18) ≈ 0.07 of it
    assert abs(seen.mean() - checks.mean()) < 1.0


def test_with_the_fovea_more_of_the_kept_keypoints_lie_near_the_centre():
    from babblelab.mind.perception.features import SiftParams, sift_features

    # The same busy checks over the whole frame: only the fovea can favour the middle.
    rng = np.random.default_rng(4)
    tiles = rng.integers(30, 226, (32, 32)).repeat(8, axis=0).repeat(8, axis=1).astype(np.uint8)
    frame = np.repeat(tiles[..., None], 3, axis=2)

    def share_near_centre(fovea: float) -> float:
        _, positions = sift_features(frame, SiftParams(fovea=fovea))
        assert len(positions) == 150  # the cap is reached either way: which ones are kept is what changes
        return float((((positions - 0.5) ** 2).sum(axis=1) < 0.3**2).mean())

    assert share_near_centre(0.3) > share_near_centre(0.0) + 0.2


def test_the_fovea_is_a_checked_parameter():
    import pytest

    from babblelab.mind.perception.sift import ParameterError, PerceptionParams

    assert PerceptionParams.from_mapping({"sift.fovea": 0}).sift.fovea == 0.0  # off: the frame as it is
    with pytest.raises(ParameterError, match=r"sift\.fovea must be between 0 and 10, got -0.1"):
        PerceptionParams.from_mapping({"sift.fovea": -0.1})


def test_mirrored_descriptors_are_what_sift_gives_on_the_mirror_image():
    from babblelab.mind.perception.features import SiftParams, mirrored, sift_features

    plain = SiftParams(fovea=0.0)
    errors, unpermuted = [], []
    for k in range(3):
        frame = rendered_view(STUDY.objects[k].id, 700 + k)
        descriptors, positions = sift_features(frame, plain)
        flipped, flipped_positions = sift_features(np.ascontiguousarray(frame[:, ::-1]), plain)
        guessed, guessed_positions = mirrored(descriptors, positions)
        for descriptor, guess, where in zip(descriptors, guessed, guessed_positions):
            # the mirror image's keypoint at the same place (pixel centres shift x by one pixel)
            distance = np.abs(flipped_positions - where).max(axis=1) * 192
            if distance.min() < 1.5:
                match = flipped[np.argmin(distance)]
                errors.append(np.linalg.norm(guess - match))
                unpermuted.append(np.linalg.norm(descriptor - match))
    assert len(errors) > 100
    assert np.median(errors) < 0.2 < np.median(unpermuted)


def test_mirror_learning_is_an_option_that_takes_a_second_step_and_replays_identically():
    import pytest

    from babblelab.mind.perception.sift import ParameterError, PerceptionParams

    assert PerceptionParams().mirror_learning is False
    with pytest.raises(ParameterError, match="'mirror_learning' must be bool"):
        PerceptionParams.from_mapping({"mirror_learning": 1})
    params = PerceptionParams.from_mapping({"mirror_learning": True})
    first, replay = (SiftPerceiver(STUDY, np.array([0]), seed=5, params=params) for _ in range(2))
    plain = SiftPerceiver(STUDY, np.array([0]), seed=5)
    assert np.array_equal(first.state()["codebooks"], plain.state()["codebooks"])  # one development for both
    for robot in (first, replay, plain):
        hand_over(robot, [0, 0, 0], [0, 1, 2], seed_base=400)
    assert first.state_digest() == replay.state_digest()
    assert np.array_equal(first.state()["codebooks"], plain.state()["codebooks"])  # the map learns each view once
    assert not np.allclose(first.state()["weights"], plain.state()["weights"])
