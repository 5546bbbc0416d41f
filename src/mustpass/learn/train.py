"""Training a probe network and loading it back, under the first import path of those names.

The names live in :mod:`mustpass.learn.samples` (datasets as arrays),
:mod:`mustpass.learn.metrics` (losses, scores, rules and baselines, rankings),
:mod:`mustpass.learn.fitting` (the optimisation), :mod:`mustpass.learn.curves`
(training curves), :mod:`mustpass.learn.store` (model directories) and
:mod:`mustpass.learn.training` (:func:`train`); this module re-exports them, so
``from mustpass.learn.train import read_samples`` keeps working.
"""

from __future__ import annotations

from mustpass.learn.curves import CURVE_COLUMNS, CURVES_FILE, plot_curves, smooth
from mustpass.learn.fitting import CURVE_ROWS_PER_EPOCH, FitResult, TrainConfig, fit
from mustpass.learn.inputs import resolve_device
from mustpass.learn.metrics import (
    LOSSES,
    TRAIN_METRIC_SAMPLES,
    baseline_predictions,
    evaluate_samples,
    fresh_metrics,
    local_search_ranking,
    model_ranking,
    oracle_samples,
    set_loss,
)
from mustpass.learn.samples import Samples, read_samples
from mustpass.learn.store import (
    CONFIG_FILE,
    MODEL_FORMAT,
    MODEL_FORMAT_VERSION,
    WEIGHTS_FILE,
    load_model,
    load_net,
    read_model_dir,
    save_model,
)
from mustpass.learn.training import ARCH_DEFAULTS, train

__all__ = ["TrainConfig", "Samples", "FitResult", "LOSSES", "ARCH_DEFAULTS", "train", "fit", "save_model",
           "read_samples", "evaluate_samples", "fresh_metrics", "set_loss", "oracle_samples", "model_ranking",
           "local_search_ranking", "load_model", "read_model_dir", "load_net", "baseline_predictions", "smooth",
           "resolve_device", "MODEL_FORMAT", "WEIGHTS_FILE", "CONFIG_FILE", "MODEL_FORMAT_VERSION", "CURVES_FILE",
           "CURVE_COLUMNS", "CURVE_ROWS_PER_EPOCH", "TRAIN_METRIC_SAMPLES", "plot_curves"]
