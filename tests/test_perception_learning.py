"""The perceptron rule by hand, and learning on rendered views (real SIFT, real SOM)."""

import numpy as np

from babblelab.mind.perception.evaluate import evaluate_rendered
from babblelab.mind.perception.perceptron import internal_state_prediction, widrow_hoff


def test_widrow_hoff_matches_a_hand_computed_2x2_step():
    weights = np.array([[0.5, -1.0],
                        [2.0, 0.0]])
    vf = np.array([1.0, 2.0])
    ris = np.array([1.0, 0.0])
    # ISP = Wᵀ·VF = [0.5·1 + 2·2, −1·1 + 0·2] = [4.5, −1.0]
    assert np.allclose(internal_state_prediction(weights, vf), [4.5, -1.0])
    # error = RIS − ISP = [−3.5, 1.0]; ΔW_ij = 0.1 · VF_i · error_j
    expected = weights + np.array([[-0.35, 0.1],
                                   [-0.70, 0.2]])
    assert np.allclose(widrow_hoff(weights, vf, ris, learning_rate=0.1), expected)


def test_widrow_hoff_moves_the_prediction_toward_the_observed_response():
    weights = np.zeros((3, 2))
    vf = np.array([0.6, 0.8, 1.0])
    ris = np.array([1.0, 0.0])
    after = widrow_hoff(weights, vf, ris, learning_rate=0.2)
    before_error = np.abs(ris - internal_state_prediction(weights, vf)).sum()
    after_error = np.abs(ris - internal_state_prediction(after, vf)).sum()
    assert after_error < before_error


def test_accuracy_on_rendered_views_rises_with_training_images():
    # Same seed: the same robot and the same test views, only the amount of training differs.
    few = evaluate_rendered(train_per_class=1, seed=3, test_per_class=12)
    many = evaluate_rendered(train_per_class=8, seed=3, test_per_class=12)
    assert many["accuracy"] > few["accuracy"]
    assert many["accuracy"] >= 0.75  # far above the 1/3 of guessing
    assert few["perceiver"] == "sift"


def test_learns_views_drawn_by_another_method_than_the_renderer():
    # tests/data/photos was drawn with Pillow, other designs and backgrounds (see make_photos.py);
    # the codebook was developed on the project's own generators only, so this checks transfer, not memory.
    from pathlib import Path

    from babblelab.images.folder import load_folder
    from babblelab.mind.perception.evaluate import evaluate

    result = evaluate(load_folder(Path(__file__).parent / "data" / "photos"), train_per_class=5, seed=0)
    assert result["accuracy"] >= 0.6  # chance is 1/3


def test_learns_lit_3d_scenes_made_by_a_third_method():
    # tests/data/shaded: ray-cast 3-D objects in busy rooms (see make_shaded.py), the hardest set.
    # Measured 0.70 for seed 0 (0.66-0.71 over 5 seeds; 0.69 for seed 0 without the fovea, 0.47 with
    # the earlier global histogram).
    from pathlib import Path

    from babblelab.images.folder import load_folder
    from babblelab.mind.perception.evaluate import evaluate

    result = evaluate(load_folder(Path(__file__).parent / "data" / "shaded"), train_per_class=10, seed=0)
    assert result["test_images"] == 90
    assert result["accuracy"] >= 0.65  # chance is 1/3
