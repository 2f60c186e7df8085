"""Scoring a segmentation against ground-truth labels: precision, recall, F1 per class, and
the ISPRS filter test's errors (Sithole & Vosselman 2004): Type I, Type II, total, Cohen's kappa."""

from __future__ import annotations

import numpy as np

from ..errors import CloudContentError
from ..pointcloud.cloud import OBSTACLE, TERRAIN

__all__ = ["segmentation_scores", "format_scores", "filter_test_errors"]


def _known(predicted: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    predicted = np.asarray(predicted)
    truth = np.asarray(truth)
    if predicted.shape != truth.shape:
        raise CloudContentError(f"`predicted` and `truth` must have the same shape, got {predicted.shape} "
                                f"and {truth.shape}")
    known = truth >= 0
    return predicted[known], truth[known]


def filter_test_errors(predicted: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """The ISPRS filter test's measures, in percent (kappa as a fraction), unlabelled points ignored.

    Type I: ground rejected / ground; Type II: objects accepted as ground / objects; total:
    misclassified / all; Cohen's kappa of the 2x2 table. Ground is terrain (ASPRS class 2),
    every other labelled point an object (bridges included, as in the benchmark's labels).
    """
    p, t = _known(predicted, truth)
    n = float(len(t))
    if n == 0:
        raise CloudContentError("no labelled point to score")
    g, pg = t == TERRAIN, p == TERRAIN
    a, b = float(np.sum(g & pg)), float(np.sum(g & ~pg))  # ground kept, ground rejected
    c, d = float(np.sum(~g & pg)), float(np.sum(~g & ~pg))  # object accepted, object rejected
    po = (a + d) / n
    pe = ((a + b) * (a + c) + (c + d) * (b + d)) / (n * n)
    return {"type_i": 100.0 * b / (a + b) if a + b else 0.0, "type_ii": 100.0 * c / (c + d) if c + d else 0.0,
            "total": 100.0 * (b + c) / n, "kappa": (po - pe) / (1.0 - pe) if pe < 1.0 else 1.0}


def segmentation_scores(predicted: np.ndarray, truth: np.ndarray) -> dict[str, dict[str, float]]:
    """Per class (``terrain``, ``obstacle``): precision, recall, F1 and support.

    Points whose truth is unlabelled (-1) are ignored. Scoring rule: truth terrain is
    ASPRS class 2 (or label 0), everything else labelled is obstacle.
    """
    p, t = _known(predicted, truth)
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
