"""Figures in the spirit of Fu et al. 2005 Fig. 1, from the numbers that
`avmap synthetic --out DIR` writes (DIR/synthetic.json).

Usage: /usr/bin/python3 plot.py DIR
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402


def ellipses(ax, gaussians, color):
    for i, (mean, cov) in enumerate(zip(gaussians["means"], gaussians["covariances"])):
        values, vectors = np.linalg.eigh(np.array(cov))
        angle = np.degrees(np.arctan2(vectors[1, 1], vectors[0, 1]))
        w, h = 2 * 2 * np.sqrt(np.maximum(values[::-1], 0))  # ±2 standard deviations
        ax.add_patch(Ellipse(mean, w, h, angle=angle, fill=False, color=color, lw=1.5))
        ax.annotate(f"G{i + 1}", mean, color=color, fontsize=8, ha="center", va="center")


def scatter(ax, points, title):
    p = np.array(points)
    ax.plot(p[:, 0], p[:, 1], ".", ms=2, color="0.6")
    ax.set_title(title, fontsize=9)
    ax.set_aspect("equal", adjustable="datalim")


def main(folder):
    with open(f"{folder}/synthetic.json") as f:
        data = json.load(f)
    one = data["ratios"]["1:1"]
    half = data["ratios"]["1:2"]

    fig, axes = plt.subplots(1, 2, figsize=(8, 3.6))
    scatter(axes[0], one["train_audio"], "(a) audio: two circles")
    scatter(axes[1], one["train_visual"], "(b) video: figure eight")
    fig.tight_layout()
    fig.savefig(f"{folder}/fig1_data.png", dpi=120)

    fig, axes = plt.subplots(2, 2, figsize=(8, 7))
    scatter(axes[0, 0], one["train_audio"], "(c) R-HMM audio Gaussians (remapped), 1:1")
    ellipses(axes[0, 0], one["rhmm_model"]["audio"], "tab:blue")
    scatter(axes[0, 1], one["train_visual"], "(d) R-HMM visual Gaussians (position), 1:1")
    ellipses(axes[0, 1], one["rhmm_model"]["visual"], "tab:red")
    scatter(axes[1, 0], one["train_audio"], "(e) LMS-HMM audio marginals, 1:1")
    ellipses(axes[1, 0], one["joint_model"]["audio"], "tab:blue")
    scatter(axes[1, 1], one["train_visual"], "(f) LMS-HMM visual marginals, 1:1")
    ellipses(axes[1, 1], one["joint_model"]["visual"], "tab:red")
    fig.tight_layout()
    fig.savefig(f"{folder}/fig1_models_1to1.png", dpi=120)

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.8))
    scatter(axes[0], one["test_audio"], "(g) audio input (test)")
    truth = np.array(one["test_visual"])
    for ax, name, label in ((axes[1], "lms", "(h) LMS-HMM output"), (axes[2], "hmmi", "(i) HMMI output")):
        pred = np.array(one["methods"][name]["prediction"])
        ax.plot(truth[:, 0], truth[:, 1], "-", color="0.75", lw=1, label="true")
        ax.plot(pred[:, 0], pred[:, 1], ".-", color="tab:green", ms=2, lw=0.8, label="predicted")
        m = one["methods"][name]
        ax.set_title(f"{label}\nCC {m['cc_mean']:.4f}, NMSE {m['nmse_mean']:.4f}", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(f"{folder}/fig1_synthesis_1to1.png", dpi=120)

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.8))
    scatter(axes[0], half["train_audio"], "(j) R-HMM audio Gaussians, 1:2")
    ellipses(axes[0], half["rhmm_model"]["audio"], "tab:blue")
    scatter(axes[1], half["train_visual"], "(k) R-HMM visual Gaussians, 1:2")
    ellipses(axes[1], half["rhmm_model"]["visual"], "tab:red")
    noswitch = data["ratios"]["1:2 no-switch test"]
    t = np.arange(len(half["test_visual"]))
    truth = np.array(half["test_visual"])
    axes[2].plot(t, truth[:, 1], color="0.6", lw=1, label="true (test with switches)")
    axes[2].plot(t, np.array(half["methods"]["rhmm"]["prediction"])[:, 1], color="tab:green", lw=1, label="R-HMM")
    truth2 = np.array(noswitch["test_visual"])
    axes[2].plot(t, truth2[:, 1] - 2.0, color="0.6", lw=1, ls="--", label="true (no-switch test) − 2")
    axes[2].plot(t, np.array(noswitch["methods"]["rhmm"]["prediction"])[:, 1] - 2.0, color="tab:orange", lw=1,
                 label="R-HMM, no-switch test − 2")
    axes[2].set_title("(l) R-HMM video y(t), 1:2", fontsize=9)
    axes[2].legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    fig.savefig(f"{folder}/fig1_rhmm_1to2.png", dpi=120)
    print(f"wrote figures to {folder}")


if __name__ == "__main__":
    main(sys.argv[1])
