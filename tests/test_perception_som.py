"""Our SOM codebook against MiniSom, and the codebook's own behaviour."""

import numpy as np
from minisom import MiniSom

from babblelab.images.render import OBJECT_IDS, rendered_view
from babblelab.mind.perception.features import sift_descriptors
from babblelab.mind.perception.som import (SomParams, adapt_online, best_matching_units, quantisation_error,
                                           train_som)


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
