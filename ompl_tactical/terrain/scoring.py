"""Scoring a segmentation against ground-truth labels: precision, recall, F1 per class."""

from __future__ import annotations

import numpy as np

from ..errors import CloudContentError
from ..pointcloud.cloud import OBSTACLE, TERRAIN

__all__ = ["segmentation_scores", "format_scores"]


def segmentation_scores(predicted: np.ndarray, truth: np.ndarray) -> dict[str, dict[str, float]]:
    """Per class (``terrain``, ``obstacle``): precision, recall, F1 and support.

    Points whose truth is unlabelled (-1) are ignored. Scoring rule: truth terrain is
    ASPRS class 2 (or label 0), everything else labelled is obstacle.
    """
    predicted = np.asarray(predicted)
    truth = np.asarray(truth)
    if predicted.shape != truth.shape:
        raise CloudContentError(f"`predicted` and `truth` must have the same shape, got {predicted.shape} "
                         f"and {truth.shape}")
    known = truth >= 0
    p, t = predicted[known], truth[known]
    out: dict[str, dict[str, float]] = {}
    for name, cls in (("terrain", TERRAIN), ("obstacle", OBSTACLE)):
        tp = float(np.sum((p == cls) & (t == cls)))
        fp = float(np.sum((p == cls) & (t != cls)))
        fn = float(np.sum((p != cls) & (t == cls)))
        prec = tp / (tp + fp) if tp + fp else 0.0
        rec = tp / (tp + fn) if tp + fn else 0.0
        f1 = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
        out[name] = {"precision": prec, "recall": rec, "f1": f1, "support": int(tp + fn)}
    return out


def format_scores(name: str, scores: dict) -> str:
    """:func:`segmentation_scores` in one line, prefixed by ``name``."""
    t, o = scores["terrain"], scores["obstacle"]
    return (f"{name}: terrain P {t['precision']:.3f} R {t['recall']:.3f} F1 {t['f1']:.3f} | "
            f"obstacle P {o['precision']:.3f} R {o['recall']:.3f} F1 {o['f1']:.3f}")
