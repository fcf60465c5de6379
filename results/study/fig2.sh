#!/usr/bin/env bash
# Fig. 2: (a, b) LDA features with and without the ±5-frame context;
# (c, d) full vs diagonal covariance (LDA, M = 1); the three methods, N over
# the Fig. 3 grid (the paper shows N = 24 for (c, d)). → fig2.md, fig2_*.png
source "$(dirname "$0")/common.sh"
sweep --method rhmm,lms,hmmi --features lda -N 5,8,12,16,24,36,48,64 -M 1 --cov full,diag --context on,off
report fig2
