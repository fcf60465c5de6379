"""Corpora into arrays: a manifest (``avmap corpus manifest``) or a STEM-E2VA folder.

``read(stem_e2va="…/stem-e2va", split="test", speakers=["CXYF"])`` gives one
dict per utterance: id, speaker, split, text, take, audio (samples), sample_rate,
visual (frames × the layout's channels, at motion_rate) and channels; audio and
motion are cut to the shorter of the two, and an utterance whose durations
differ by more than ``tolerance`` seconds raises ValueError naming it.
"""
from . import _avmap

__all__ = ["read"]


def read(manifest=None, stem_e2va=None, split="", speakers=(), tolerance=0.05):
    if (manifest is None) == (stem_e2va is None):
        raise ValueError("give one of manifest= or stem_e2va=")
    return _avmap.read_corpus(str(manifest or ""), str(stem_e2va or ""), split, list(speakers), tolerance)
