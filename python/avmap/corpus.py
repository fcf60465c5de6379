"""Corpora into arrays: a manifest (``avmap corpus manifest``) or a STEM-E2VA folder.

``read(stem_e2va="…/stem-e2va", split="test", speakers=["CXYF"], features="mfcc")``
gives one dict per usable utterance, frame-synchronous as ``avmap train``
sees it: ``audio`` (frames × the feature set's dimensions, with the
±5-frame context unless ``context=False``), ``visual`` (frames × the layout's
channels, mm) and ``articulators`` (frames × MH, MW, …), at ``frame_rate``
(the front end's, 60 per second by default), under the corpus policy
(``tolerance``, ``strict``: an unusable utterance is skipped with a
``UserWarning`` naming it and why, or with ``strict=True`` raises) and
through the feature cache (``cache=FOLDER``, shared with the CLI's
``--cache``). Also ``id``, ``speaker``, ``split``, ``text``, ``take``,
``channels``, ``articulator_names``.

Without ``features`` it gives the recordings as they are: ``audio``
(samples), ``sample_rate``, ``visual`` at ``motion_rate``, cut to the
shorter of the two; an utterance whose durations differ by more than
``tolerance`` seconds raises ValueError naming it.

A split, speaker or utterance id the corpus does not have raises ValueError
listing the valid ones; ``speakers`` and ``utterances`` are lists (a
speaker may be ``"A+B"`` or ``"all"``, as on the command line).
"""
import json
import warnings

from . import _avmap
from ._checks import count, number, text_list

__all__ = ["read"]

SETS = ("pp", "lpc", "lsf", "mfcc", "pcbf", "comb")


def read(manifest=None, stem_e2va=None, split="", speakers=(), utterances=(), tolerance=0.05, features=None, context=True,
         front_end=None, cache=None, strict=False, threads=0):
    if (manifest is None) == (stem_e2va is None):
        raise ValueError("corpus.read: give one of manifest= or stem_e2va=")
    if not isinstance(split, str):
        raise TypeError(f"split: expected a string, got {type(split).__name__}")
    speakers = text_list(speakers, "speakers")
    utterances = text_list(utterances, "utterances")
    tolerance = number(tolerance, "tolerance", 0.0)
    if features is not None and features not in SETS:
        raise ValueError(f"features: {features!r} is not one of {', '.join(SETS)} (or None for the recordings as they are)"
                         + ("; 'lda' is fitted on a training split: read 'comb' and fit features.lda" if features == "lda" else ""))
    if front_end is not None and not isinstance(front_end, dict):
        raise TypeError(f"front_end: expected a dict of settings (features.default_front_end()), got {type(front_end).__name__}")
    out, skipped, notes = _avmap.read_corpus(str(manifest or ""), str(stem_e2va or ""), split, speakers, utterances, tolerance,
                                             bool(strict), features or "", bool(context),
                                             "" if front_end is None else json.dumps(front_end), str(cache or ""),
                                             count(threads, "threads", 0, _avmap.max_threads()))
    for note in notes:
        warnings.warn(f"corpus.read: {note}", stacklevel=2)
    for utterance, reason in skipped:
        warnings.warn(f"corpus.read: skipping {utterance}: {reason}", stacklevel=2)
    return out
