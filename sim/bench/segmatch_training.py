"""Training SegMatch's random-forest matcher from simulated sequences and their truth (``legosm-bench train-segmatch``).

Per scenario (simulated once into ``work/``; an existing sequence folder is reused):

1. the LeGO-LOAM front end (``legosm.LegoSM``, loop closure off) makes keyframes that keep their
   non-ground clouds; their poses are then replaced by the truth poses (interpolated at the time
   each keyframe pose holds), so segments are placed exactly;
2. a :class:`legosm.loops.segmatch.SegmentMap` segments the keyframes as the detector would;
3. **positives**: two stored segments seen in different visits (>= ``min_gap_s`` apart) whose truth
   centroids lie within ``positive_centroid_m`` (1 m) and whose points overlap: at least
   ``overlap_ratio`` (50 %) of each segment's points lie within ``overlap_m`` (0.4 m) of the other's;
   **negatives**: the retrieval candidates (``knn`` nearest in standardised descriptor space, as at
   run time) whose truth centroids are more than ``negative_centroid_m`` (3 m) apart, plus as many
   random distant pairs. Pairs in between are ambiguous and left out;
4. a ``RandomForestClassifier`` (25 trees of depth <= 6, >= 50 pairs per leaf, balanced classes,
   seeded) is fitted on the pair features of the training
   scenarios and scored (precision / recall at the acceptance probability) on the held-out ones.

The model is written as :class:`legosm.loops.segmatch.classifier.ForestModel` (.npz) with the
training record in its ``meta``.
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from legosm.config import LegoSMConfig
from legosm.io.atomic import atomic_write_bytes, atomic_write_text
from legosm.io.sequence import SequenceReader
from legosm.io.tum import read_tum
from legosm.loops.segmatch import SegmentMap
from legosm.loops.segmatch.classifier import ForestModel, pair_features
from legosm.loops.segmatch.descriptors import FEATURE_NAMES

__all__ = ["PairSet", "collect_pairs", "train_segmatch"]

log = logging.getLogger("legosm.bench")

#: SegMatchConfig fields that change the segments (and so the training pairs).
_SEGMENTATION_KEYS = ("points_leaf_m", "window_m", "window_spacing_m", "radius_m", "boundary_margin_m",
                      "segmentation_interval_m", "segmenter", "tolerance_m", "min_points", "max_points",
                      "max_normal_angle_deg", "max_curvature", "duplicate_distance_m", "min_time_between_s")


@dataclass
class PairSet:
    """Training pairs of one or more scenarios: descriptor rows ``f1``/``f2`` (P, D), ``label`` (P,) 0/1."""

    f1: np.ndarray
    f2: np.ndarray
    label: np.ndarray
    features: np.ndarray  # (S, D) every segment's descriptor (for the standardisation statistics)

    @classmethod
    def concat(cls, sets: list["PairSet"]) -> "PairSet":
        return cls(*(np.concatenate([getattr(s, k) for s in sets]) for k in ("f1", "f2", "label", "features")))

    @property
    def positives(self) -> int:
        return int(self.label.sum())


def _overlap(a: np.ndarray, b: np.ndarray, radius: float) -> float:
    """Share of the points of ``a`` within ``radius`` of a point of ``b``."""
    d, _ = cKDTree(b).query(a, k=1, distance_upper_bound=radius)
    return float(np.mean(np.isfinite(d)))


def segment_map_from_truth(sequence: Path, cfg: LegoSMConfig) -> tuple[SegmentMap, np.ndarray, list]:
    """(segment map over truth-posed keyframes, (S, 3) truth world centroids, keyframes) of a sequence folder."""
    from legosm.pipeline import LegoSM

    reader = SequenceReader(sequence)
    gt = read_tum(Path(sequence) / "ground_truth.tum")
    sm_cfg = cfg.loop.segmatch
    slam = LegoSM(cfg.with_overrides({"loop": {"method": "none"}}), reader.sensor,
                  keyframe_points_leaf_m=sm_cfg.points_leaf_m)
    for stamp, scan in zip(reader.stamps, reader):
        slam.process(scan, stamp)
    kfs = slam.keyframes
    T_gt = gt.interpolate(np.array([slam.keyframe_time(k.id) for k in kfs]))
    for kf, T in zip(kfs, T_gt):
        kf.T_world_lidar = T
    smap = SegmentMap(sm_cfg, keep_points=True)
    for i in range(len(kfs)):
        if smap.due(kfs[: i + 1]):
            smap.segment(kfs[: i + 1])
    return smap, smap.world_centroids(kfs), kfs


def collect_pairs(sequence: Path, cfg: LegoSMConfig, *, min_gap_s: float = 60.0, positive_centroid_m: float = 1.0,
                  negative_centroid_m: float = 3.0, overlap_m: float = 0.4, overlap_ratio: float = 0.5,
                  knn: int = 25, seed: int = 0, cache: bool = False) -> PairSet:
    """The labelled segment pairs of one sequence (see the module docstring).

    ``cache``: keep them in ``<sequence>/segmatch_pairs-<hash>.npz``, the hash covering the front-end and
    segmentation settings and these arguments, so retraining with other forest settings skips the front end.
    """
    import hashlib

    dump = cfg.model_dump(mode="json")
    seg = {k: v for k, v in dump["loop"]["segmatch"].items() if k in _SEGMENTATION_KEYS}
    front = {k: dump[k] for k in ("projection", "ground", "segmentation", "features", "deskew", "odometry")}
    key = json.dumps([front, seg, min_gap_s, positive_centroid_m, negative_centroid_m, overlap_m, overlap_ratio, knn,
                      seed], sort_keys=True)
    path = Path(sequence) / f"segmatch_pairs-{hashlib.sha1(key.encode()).hexdigest()[:12]}.npz"
    if cache and path.is_file():
        with np.load(path) as z:
            return PairSet(z["f1"], z["f2"], z["label"], z["features"])
    pairs = _collect_pairs(sequence, cfg, min_gap_s, positive_centroid_m, negative_centroid_m, overlap_m,
                           overlap_ratio, knn, seed)
    if cache:
        import io

        buf = io.BytesIO()
        np.savez_compressed(buf, f1=pairs.f1, f2=pairs.f2, label=pairs.label, features=pairs.features)
        atomic_write_bytes(path, buf.getvalue())
    return pairs


def _collect_pairs(sequence, cfg, min_gap_s, positive_centroid_m, negative_centroid_m, overlap_m, overlap_ratio,
                   knn, seed) -> PairSet:
    smap, world, kfs = segment_map_from_truth(sequence, cfg)
    feats = smap.features
    good = np.flatnonzero(np.all(np.isfinite(feats), axis=1))
    world_pts = [np.asarray(p, dtype=np.float64) @ kfs[a].T_world_lidar[:3, :3].T + kfs[a].T_world_lidar[:3, 3]
                 for p, a in zip(smap.points, smap.anchor)]

    def apart(i, j):  # seen in different visits
        first, last = smap.first_seen, smap.last_seen
        return (first[j] - last[i] >= min_gap_s) | (first[i] - last[j] >= min_gap_s)

    pos, neg = [], []
    tree = cKDTree(world[good])
    for a, b in tree.query_pairs(positive_centroid_m, output_type="ndarray"):
        i, j = good[a], good[b]
        if apart(i, j) and min(_overlap(world_pts[i], world_pts[j], overlap_m),
                               _overlap(world_pts[j], world_pts[i], overlap_m)) >= overlap_ratio:
            pos.append((i, j))
    # Hard negatives: what retrieval proposes (nearest in standardised features) that is truly elsewhere.
    z = (feats[good] - feats[good].mean(axis=0)) / np.maximum(feats[good].std(axis=0), 1e-9)
    k = min(knn + 1, len(good))
    _, nn = cKDTree(z).query(z, k=k)
    ii = np.repeat(good, k)
    jj = good[nn.ravel()]
    far = np.linalg.norm(world[ii] - world[jj], axis=1) > negative_centroid_m
    sel = far & apart(ii, jj)
    neg.extend(zip(ii[sel], jj[sel]))
    rng = np.random.default_rng(seed)
    n_rand = len(neg)
    ri, rj = rng.choice(good, n_rand), rng.choice(good, n_rand)
    sel = (np.linalg.norm(world[ri] - world[rj], axis=1) > negative_centroid_m) & apart(ri, rj)
    neg.extend(zip(ri[sel], rj[sel]))
    pairs = np.array(pos + neg, dtype=np.int64).reshape(-1, 2)
    label = np.concatenate([np.ones(len(pos)), np.zeros(len(neg))]).astype(np.int8)
    # Both orders: the pair features are not symmetric.
    f1 = np.concatenate([feats[pairs[:, 0]], feats[pairs[:, 1]]])
    f2 = np.concatenate([feats[pairs[:, 1]], feats[pairs[:, 0]]])
    log.info("%s: %d segments, %d positive and %d negative pairs", sequence, len(good), len(pos), len(neg))
    return PairSet(f1, f2, np.concatenate([label, label]), feats[good])


def precision_recall(model: ForestModel, pairs: PairSet, threshold: float) -> dict:
    """Classifier precision and recall on ``pairs`` at the acceptance ``threshold``."""
    p = model.predict_proba(pair_features(pairs.f1, pairs.f2))
    accept = p >= threshold
    tp = int(np.sum(accept & (pairs.label == 1)))
    return {"pairs": int(len(p)), "positives": int(pairs.label.sum()), "accepted": int(accept.sum()),
            "precision": tp / max(int(accept.sum()), 1), "recall": tp / max(int(pairs.label.sum()), 1)}


def train_segmatch(train: dict[str, PairSet], test: dict[str, PairSet], *, threshold: float = 0.5, seed: int = 0,
                   n_trees: int = 25, max_depth: int = 6, min_samples_leaf: int = 50) -> ForestModel:
    """Fit the forest on the ``train`` pairs (by scenario label) and score it on ``test``.

    Shallow trees generalise to unseen worlds: on the held-out loop corridor (seed 0) a depth-12 /
    leaf-5 forest kept 27 % of the true pairs at P >= 0.65 (45 % at 0.5), depth 6 / leaf 50 keeps 80 % at
    0.5 with precision 0.06 (the fallback distance threshold: 76 % at 0.036).
    """
    import sklearn
    from sklearn.ensemble import RandomForestClassifier

    data = PairSet.concat(list(train.values()))
    if data.positives == 0 or data.positives == len(data.label):
        raise ValueError("training needs both positive and negative pairs (no revisits in the training scenarios?)")
    forest = RandomForestClassifier(n_estimators=n_trees, max_depth=max_depth, min_samples_leaf=min_samples_leaf,
                                    class_weight="balanced", random_state=seed, n_jobs=1)
    forest.fit(pair_features(data.f1, data.f2), data.label)
    mean, std = data.features.mean(axis=0), data.features.std(axis=0)
    model = ForestModel.from_sklearn(forest, mean, std)
    meta = {"feature_names": list(FEATURE_NAMES), "threshold": threshold, "seed": seed, "n_trees": n_trees,
            "max_depth": max_depth, "min_samples_leaf": min_samples_leaf, "sklearn": sklearn.__version__,
            "train": {k: precision_recall(model, v, threshold) for k, v in train.items()},
            "test": {k: precision_recall(model, v, threshold) for k, v in test.items()}}
    return ForestModel(**{**model.__dict__, "meta": meta})


def write_model(model: ForestModel, out: Path) -> None:
    """Write the model atomically (temporary name, then rename)."""
    import io

    buf = io.BytesIO()
    model.save(buf)
    atomic_write_bytes(out, buf.getvalue())
    atomic_write_text(out.with_suffix(".json"), json.dumps(model.meta, indent=2, sort_keys=True) + "\n")
