"""avmap.Mapper and avmap.metrics: the engine's mappers and the paper's scores from Python."""
import numpy as np
import pytest

import avmap
from avmap import metrics


def test_scores_by_hand():
    truth = np.array([[0.0], [1.0], [2.0], [3.0]])
    predicted = np.array([[0.0], [2.0], [2.0], [4.0]])
    s = metrics.score(predicted, truth)
    assert s["nmse"][0] == pytest.approx(((predicted - truth) ** 2).mean() / truth.var(), rel=1e-12)  # 0.5 / 1.25
    assert s["cc"][0] == pytest.approx(np.corrcoef(predicted[:, 0], truth[:, 0])[0, 1], rel=1e-12)
    same = metrics.score(truth, truth)
    assert same["cc"][0] == pytest.approx(1.0) and same["nmse"][0] == pytest.approx(0.0)
    assert np.isnan(metrics.score(np.ones((4, 1)), truth)["cc"][0])  # a constant prediction: undefined


def test_evaluate_pools_and_averages_sentences():
    rng = np.random.RandomState(0)
    truth = [rng.normal(size=(30, 2)), rng.normal(size=(50, 2))]
    predicted = [t + 0.3 * rng.normal(size=t.shape) for t in truth]
    e = metrics.evaluate(predicted, truth)
    pooled = metrics.score(np.vstack(predicted), np.vstack(truth))
    np.testing.assert_allclose(e["pooled"]["cc"], pooled["cc"], rtol=1e-12)
    np.testing.assert_allclose(e["sentence_mean"]["nmse"], np.mean([s["nmse"] for s in e["per_sentence"]], axis=0), rtol=1e-12)
    filtered = metrics.evaluate(predicted, truth, mean_filter=True)
    np.testing.assert_allclose(filtered["per_sentence"][0]["cc"], metrics.score(metrics.mean_filter(predicted[0]), truth[0])["cc"])
    np.testing.assert_allclose(metrics.mean_filter(np.array([[0.0], [3.0], [6.0], [9.0]]))[:, 0], [1.5, 3.0, 6.0, 7.5])
    with pytest.raises(ValueError):
        metrics.evaluate(predicted[:1], truth)


def paired(n_sequences, seed):
    """Audio and visual sequences driven by one hidden 3-state chain."""
    rng = np.random.RandomState(seed)
    audio_means = np.array([[0, 0, 0, 0], [4, 1, -2, 0], [-3, 3, 1, 2]], dtype=float)
    visual_means = np.array([[0, 0], [2, 1], [-1, 2]], dtype=float)
    audio, visual = [], []
    for _ in range(n_sequences):
        states = np.repeat(rng.randint(0, 3, size=12), 10)
        audio.append(audio_means[states] + 0.5 * rng.normal(size=(len(states), 4)))
        visual.append(visual_means[states] + 0.2 * rng.normal(size=(len(states), 2)))
    return audio, visual


@pytest.mark.parametrize("method", ["rhmm", "lms", "hmmi", "lms-mlpg", "hmmi-mlpg"])
def test_a_mapper_predicts_the_visual_trajectory(method, tmp_path):
    audio, visual = paired(20, 1)
    test_audio, test_visual = paired(5, 2)
    m = avmap.Mapper(method=method, n_states=3, n_iter=30, random_state=0).fit(audio, visual)
    assert (m.audio_dim, m.visual_dim) == (4, 2)
    predicted = m.predict(test_audio)
    assert len(predicted) == 5 and predicted[0].shape == (120, 2)
    cc = metrics.evaluate(predicted, test_visual)["pooled"]["cc"]
    assert np.all(cc > 0.8), cc
    one = m.predict(test_audio[0])
    np.testing.assert_array_equal(one, predicted[0])
    m.save(tmp_path / "mapper.npz")
    back = avmap.load_mapper(tmp_path / "mapper.npz")
    assert back.method == method
    np.testing.assert_array_equal(back.predict(test_audio[0]), one)


def test_mapper_errors():
    audio, visual = paired(3, 3)
    with pytest.raises(ValueError, match="unknown"):
        avmap.Mapper(method="dtw").fit(audio, visual)
    with pytest.raises(ValueError):
        avmap.Mapper(n_states=2).fit(audio, [v[:-1] for v in visual])  # lengths differ
    with pytest.raises(ValueError, match="not fitted"):
        avmap.Mapper().predict(audio[0])


def test_lda_and_pca():
    audio, visual = paired(10, 4)
    lda = avmap.features.lda(audio, visual, dims=2, codewords=3)
    z = lda.apply(audio[0])
    assert z.shape == (120, 2)
    assert np.all(np.diff(lda.eigenvalues) <= 0)  # descending
    pca = avmap.features.pca(visual, 2)
    coded = pca.project(visual[0])
    np.testing.assert_allclose(pca.back_project(coded), visual[0], atol=1e-8)  # two channels, two components: exact
    assert pca.explained == pytest.approx(1.0)
    one = avmap.features.pca(visual, 1)
    assert one.explained < 1.0 and one.variances.shape == (1,)
