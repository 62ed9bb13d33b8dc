#!/usr/bin/env python3
"""Writes tests/data/eyes/ias-means.csv from the Indiana Aberration Study files.

The population statistics of Thibos, Bradley & Hong 2002 (Ophthal. Physiol.
Opt. 22:427, "A statistical model of the aberration structure of normal,
well-corrected eyes"; the same 200 eyes of 100 subjects as Thibos, Hong,
Bradley & Cheng 2002, J. Opt. Soc. Am. A 19:2329) ship as MATLAB files
IASstats30/45/60/75.mat, the data of Thibos's VirtualEyes.m. ISETBio carried
them (github isetbio/isetbio, external/thibosvirtualeyes/, last at the parent
of commit 741d0e66; blob of IASstats60.mat 27b53740). Each holds sample_mean
and sd (µm, OSA/ANSI order from j = 0) and OU, the 200 eyes' coefficients.

Usage: tools/ias-means.py DIR_WITH_MAT_FILES > tests/data/eyes/ias-means.csv
Needs scipy. The script checks that sample_mean is the mean of OU before
writing it.
"""
import sys
import numpy as np
import scipy.io

d = sys.argv[1]
print("# Indiana Aberration Study means and SDs of Zernike coefficients (um, OSA/ANSI j),")
print("# per pupil diameter; written by tools/ias-means.py from IASstats*.mat (see there).")
print("pupil_mm,j,mean_um,sd_um,eyes")
for tag, pupil in (("30", 3.0), ("45", 4.5), ("60", 6.0), ("75", 7.5)):
    m = scipy.io.loadmat(f"{d}/IASstats{tag}.mat")
    mean = m["sample_mean"].ravel()
    sd = m["sd"].ravel()
    ou = m["OU"]
    assert np.abs(ou.mean(axis=0) - mean).max() < 1e-12, tag
    assert np.abs(ou.std(axis=0, ddof=1) - sd).max() < 1e-12, tag
    for j, (c, s) in enumerate(zip(mean, sd)):
        print(f"{pupil},{j},{c:.9g},{s:.9g},{ou.shape[0]}")
