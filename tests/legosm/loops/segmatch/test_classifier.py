"""The exported random forest equals scikit-learn's predict_proba; model files load or fail clearly."""
import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier

from legosm.errors import FormatError
from legosm.loops.segmatch.classifier import ForestModel, load_model, pair_features


@pytest.fixture(scope="module")
def forest():
    rng = np.random.default_rng(0)
    f1, f2 = rng.normal(size=(3000, 14)), rng.normal(size=(3000, 14))
    same = rng.random(3000) < 0.3
    f2[same] = f1[same] + rng.normal(0, 0.05, (same.sum(), 14))
    X = pair_features(f1, f2)
    rf = RandomForestClassifier(n_estimators=7, max_depth=8, random_state=0).fit(X, same.astype(int))
    return rf, X


def test_export_equals_sklearn(forest, tmp_path):
    rf, X = forest
    model = ForestModel.from_sklearn(rf, np.zeros(14), np.ones(14), {"note": "test"})
    assert np.allclose(model.predict_proba(X), rf.predict_proba(X)[:, 1], atol=1e-6)
    model.save(tmp_path / "m.npz")
    back = load_model(tmp_path / "m.npz")
    assert back.meta == {"note": "test"} and back.n_trees == 7
    assert np.allclose(back.predict_proba(X), rf.predict_proba(X)[:, 1], atol=1e-6)


def test_pair_features_layout():
    f1, f2 = np.array([[1.0, -2.0]]), np.array([[3.0, -2.0]])
    assert np.allclose(pair_features(f1, f2), [[2, 0, 2 / 3, 0, 2, 0, 1, 2, 3, 2]], atol=1e-6)


def test_default_model_ships_and_bad_files_fail_clearly(tmp_path):
    model = load_model("default")
    assert model.n_trees == 25 and len(model.feature_mean) == 14
    assert model.meta["test"], "the shipped model records its held-out scores"
    assert load_model(None) is None
    with pytest.raises(FormatError, match="not found"):
        load_model(tmp_path / "missing.npz")
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(FormatError, match="bad.npz"):
        load_model(tmp_path / "bad.npz")
    np.savez(tmp_path / "partial.npz", feature=np.zeros(3))
    with pytest.raises(FormatError, match="missing field"):
        load_model(tmp_path / "partial.npz")
