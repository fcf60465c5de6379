#!/usr/bin/env bash
# Table I: CC of MH and MW for R-HMM, LMS-HMM and HMMI (and beyond the paper lms-mlpg and hmmi-mlpg) × the seven feature
# sets × validation/test, one full-covariance Gaussian per state, N chosen
# on validation among {5, …, 64}; each speaker separately. → table1.md
source "$(dirname "$0")/common.sh"
sweep --method rhmm,lms,hmmi,lms-mlpg,hmmi-mlpg --features lpc,lsf,mfcc,pcbf,pp,comb,lda -N 5,8,12,16,24,36,48,64 -M 1 --cov full --context on
report table1
