"""Second stage of SegMatch: does a candidate pair of segments show the same physical thing?

``pair_features(f1, f2)``: per descriptor column [|f1 - f2|, |f1 - f2| / |f2|, |f1 - f2| / |f1|,
|f1|, |f2|] (the 2017 SegMatch layout, with its duplicated |f1| fixed), 5 x 14 = 70 columns.

``ForestModel`` is a scikit-learn ``RandomForestClassifier`` exported to plain arrays (one .npz:
every tree's split feature, threshold, children and leaf probability of "same segment") and
evaluated by a vectorised traversal, so the shipped model loads without pickle, without network
and on any scikit-learn version; ``tests`` check it equals ``predict_proba`` of the forest it came
from. The .npz also carries the feature mean and std used to standardise retrieval, and its
training metadata (JSON).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from legosm.errors import FormatError

__all__ = ["DEFAULT_MODEL", "ForestModel", "load_model", "pair_features"]

DEFAULT_MODEL = "segmatch_rf.npz"
_FIELDS = ("feature", "threshold", "left", "right", "value", "roots", "feature_mean", "feature_std", "meta")


def pair_features(f1: np.ndarray, f2: np.ndarray) -> np.ndarray:
    """(P, 5 D) pair features of the descriptor rows ``f1`` (P, D) and ``f2`` (P, D)."""
    f1, f2 = np.asarray(f1, dtype=np.float64), np.asarray(f2, dtype=np.float64)
    diff = np.abs(f1 - f2)
    a1, a2 = np.abs(f1), np.abs(f2)
    eps = 1e-9
    return np.concatenate([diff, diff / (a2 + eps), diff / (a1 + eps), a1, a2], axis=1)


@dataclass(frozen=True)
class ForestModel:
    """A random forest as flat arrays; node ``i`` of the forest splits on ``feature[i]`` at
    ``threshold[i]`` (go left when x <= threshold), leaves have ``left == -1`` and hold ``value``
    = P(same segment). ``roots[t]`` is tree t's root node."""

    feature: np.ndarray
    threshold: np.ndarray
    left: np.ndarray
    right: np.ndarray
    value: np.ndarray
    roots: np.ndarray
    feature_mean: np.ndarray  # (D,) descriptor mean for standardised retrieval
    feature_std: np.ndarray  # (D,)
    meta: dict = field(default_factory=dict)

    @classmethod
    def from_sklearn(cls, forest, feature_mean, feature_std, meta: dict | None = None) -> "ForestModel":
        """Export a fitted binary ``RandomForestClassifier`` (class 1 = same segment)."""
        classes = list(forest.classes_)
        if sorted(classes) != [0, 1]:
            raise ValueError(f"expected a binary forest with classes 0/1, got {classes}")
        pos = classes.index(1)
        feats, thr, left, right, val, roots = [], [], [], [], [], []
        offset = 0
        for est in forest.estimators_:
            t = est.tree_
            leaf = t.children_left < 0
            v = t.value[:, 0, :]
            p = v[:, pos] / np.maximum(v.sum(axis=1), 1e-12)
            roots.append(offset)
            feats.append(np.where(leaf, 0, t.feature).astype(np.int32))
            thr.append(t.threshold.astype(np.float64))
            left.append(np.where(leaf, -1, t.children_left + offset).astype(np.int32))
            right.append(np.where(leaf, -1, t.children_right + offset).astype(np.int32))
            val.append(p.astype(np.float32))
            offset += t.node_count
        return cls(np.concatenate(feats), np.concatenate(thr), np.concatenate(left), np.concatenate(right),
                   np.concatenate(val), np.array(roots, dtype=np.int32), np.asarray(feature_mean, dtype=np.float64),
                   np.asarray(feature_std, dtype=np.float64), dict(meta or {}))

    @property
    def n_trees(self) -> int:
        return len(self.roots)

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        """(P,) mean over the trees of P(same segment) for the pair features ``X`` (P, F)."""
        X = np.asarray(X, dtype=np.float64)
        if len(X) == 0:
            return np.zeros(0)
        X = np.nan_to_num(X, nan=0.0, posinf=1e9, neginf=-1e9)
        node = np.broadcast_to(self.roots, (len(X), self.n_trees)).copy()
        rows = np.arange(len(X))[:, None]
        while True:
            inner = self.left[node] >= 0
            if not inner.any():
                break
            go_left = X[rows, self.feature[node]] <= self.threshold[node]
            nxt = np.where(go_left, self.left[node], self.right[node])
            node = np.where(inner, nxt, node)
        return self.value[node].mean(axis=1).astype(np.float64)

    def save(self, path: str | Path) -> None:
        """Write the model as one compressed .npz."""
        arrays = {k: getattr(self, k) for k in _FIELDS if k != "meta"}
        np.savez_compressed(path, meta=np.array(json.dumps(self.meta, sort_keys=True)), **arrays)


def load_model(spec: str | Path | None) -> ForestModel | None:
    """'default' -> the packaged model; a path -> that .npz; None -> None (descriptor-distance fallback)."""
    if spec is None:
        return None
    if str(spec) == "default":
        ref = resources.files("legosm.loops.segmatch").joinpath("models", DEFAULT_MODEL)
        with resources.as_file(ref) as p:
            return _read(Path(p))
    return _read(Path(spec))


def _read(path: Path) -> ForestModel:
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in _FIELDS if k not in z.files]
            if missing:
                raise FormatError(f"{path}: not a SegMatch model: missing field(s) {missing}")
            arr = {k: z[k] for k in _FIELDS}
    except FileNotFoundError:
        raise FormatError(f"{path}: SegMatch model file not found") from None
    except (ValueError, OSError, EOFError) as e:
        raise FormatError(f"{path}: cannot read SegMatch model (corrupt .npz?): {e}") from None
    meta = json.loads(str(arr.pop("meta")))
    n = len(arr["feature"])
    if not all(len(arr[k]) == n for k in ("threshold", "left", "right", "value")):
        raise FormatError(f"{path}: field 'left/right/threshold/value': lengths differ from 'feature' ({n})")
    if len(arr["roots"]) == 0 or arr["roots"].max() >= n or arr["left"].max() >= n or arr["right"].max() >= n:
        raise FormatError(f"{path}: field 'roots/left/right': node index out of range")
    return ForestModel(meta=meta, **arr)
