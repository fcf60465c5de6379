#!/usr/bin/env bash
# Fig. 3: (a, b) HMMI CC vs N for every feature set; (c, d) HMMI/LDA CC vs M
# ∈ 1..6 for N ∈ {5, 8, 24, 36}; (e, f) the three methods vs N with LDA.
# → fig3.md, fig3_*.png
source "$(dirname "$0")/common.sh"
sweep --method rhmm,lms,hmmi --features lpc,lsf,mfcc,pcbf,pp,comb,lda -N 5,8,12,16,24,36,48,64 -M 1 --cov full --context on
sweep --method hmmi --features lda -N 5,8,24,36 -M 1,2,3,4,5,6 --cov full --context on
report fig3
