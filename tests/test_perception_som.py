"""Our SOM codebook against MiniSom, and the codebook's own behaviour."""

import numpy as np
from minisom import MiniSom

from babblelab.images.render import OBJECT_IDS, rendered_view
from babblelab.mind.perception.features import sift_descriptors
from babblelab.mind.perception.som import SomParams, adapt_online, best_matching_units, quantisation_error, train_som


def rendered_descriptors(views: int) -> np.ndarray:
    return np.vstack([sift_descriptors(rendered_view(OBJECT_IDS[k % 3], 500 + k)) for k in range(views)])


def test_quantisation_error_is_within_ten_percent_of_minisom_on_the_same_data():
    data = rendered_descriptors(12)
    epochs = 5
    # The same schedule for both: rate 0.5 → 0.5/3 and radius 1.5 → 0.5 (MiniSom's asymptotic
    # decay ends at a third of its start), the same number of samples presented.
    ours = train_som(data, SomParams(pretrain_epochs=epochs, batch_size=16, lr_start=0.5, lr_end=0.5 / 3,
                                     sigma_start=1.5, sigma_end=0.5), np.random.default_rng(0))
    reference = MiniSom(8, 8, data.shape[1], sigma=1.5, learning_rate=0.5, random_seed=0)
    reference.random_weights_init(data)
    reference.train_random(data, epochs * len(data))
    ours_qe, reference_qe = quantisation_error(ours, data), float(reference.quantization_error(data))
    assert abs(ours_qe - reference_qe) <= 0.10 * reference_qe, (ours_qe, reference_qe)


def test_training_lowers_quantisation_error_and_is_seeded():
    data = rendered_descriptors(6)
    params = SomParams(pretrain_epochs=3)
    untrained = data[np.random.default_rng(0).choice(len(data), params.units, replace=False)]
    trained = train_som(data, params, np.random.default_rng(0))
    assert quantisation_error(trained, data) < quantisation_error(untrained, data)
    assert np.array_equal(trained, train_som(data, params, np.random.default_rng(0)))
    assert not np.array_equal(trained, train_som(data, params, np.random.default_rng(1)))


def test_online_adaptation_pulls_the_winner_toward_the_input_and_fades():
    rng = np.random.default_rng(2)
    codebook = rng.normal(size=(64, 8)).astype(np.float32)
    sample = rng.normal(size=(1, 8)).astype(np.float32)
    winner = best_matching_units(codebook, sample)[0]
    params = SomParams()
    early = adapt_online(codebook, sample, 0, params)
    late = adapt_online(codebook, sample, 100, params)
    distance = lambda book: np.linalg.norm(book[winner] - sample[0])  # noqa: E731
    assert distance(early) < distance(codebook)
    assert np.abs(late - codebook).sum() < np.abs(early - codebook).sum()  # rate and radius decay


def test_layout_histogram_by_hand():
    from babblelab.mind.perception.som import layout_histogram

    units = np.array([0, 1, 1, 2])
    # Two keypoints near the centre (units 1 and 2), two in the corners (units 0 and 1).
    positions = np.array([[0.05, 0.05], [0.5, 0.55], [0.95, 0.9], [0.45, 0.5]])
    whole = np.array([1, 2, 1]) / 4
    centre = np.array([0, 1, 1]) / 2
    assert np.allclose(layout_histogram(units, 3, positions, "global", 1.0), whole)
    assert np.allclose(layout_histogram(units, 3, positions, "centre", 1.0, centre_radius=0.3),
                       np.r_[whole, centre])
    assert np.allclose(layout_histogram(units, 3, positions, "centre", 0.5, centre_radius=0.3),
                       np.sqrt(np.r_[whole, centre]))
    # Quadrants in reading order: top-left holds unit 0, top-right nothing (an empty cell is
    # zeros), bottom-left unit 2 (y 0.5 is the lower half), bottom-right unit 1 twice.
    pyramid = layout_histogram(units, 3, positions, "pyramid", 1.0)
    assert np.allclose(pyramid, np.r_[whole, [1, 0, 0], [0, 0, 0], [0, 0, 1], [0, 1, 0]])
    # Nested: a third histogram of the keypoints within half the centre's radius. Both central
    # keypoints lie 0.05 from the centre: inside a 0.15 disc, outside a 0.04 one (whose cell is zeros).
    nested = layout_histogram(units, 3, positions, "nested", 1.0, centre_radius=0.3)
    assert np.allclose(nested, np.r_[whole, centre, centre])
    assert np.allclose(layout_histogram(units, 3, positions, "nested", 1.0, centre_radius=0.08),
                       np.r_[whole, centre, [0, 0, 0]])


def test_a_centre_histogram_ignores_what_lies_around_the_object():
    from babblelab.mind.perception.som import layout_histogram

    units = np.array([3, 3, 0, 1, 2])
    centre_xy = np.array([[0.5, 0.5], [0.6, 0.45]])
    around = np.array([[0.02, 0.5], [0.98, 0.1], [0.5, 0.97]])
    histogram = layout_histogram(units, 4, np.vstack([centre_xy, around]), "centre_only", 1.0, centre_radius=0.3)
    assert np.allclose(histogram, [0, 0, 0, 1])
