#!/usr/bin/env python3
"""Makes welch_reference.json: scipy/statsmodels numbers padtrack-noise is checked against.

Run (needs numpy, scipy, statsmodels; not needed at test time):
    python3 -m venv /tmp/venv && /tmp/venv/bin/pip install numpy scipy statsmodels
    /tmp/venv/bin/python crates/padtrack-noise/tests/data/make_reference.py

The inputs are stored rounded to 4 decimals, so Rust parses exactly the same
doubles that scipy saw.
"""
import json
import pathlib
import warnings

import numpy as np
import scipy
import scipy.signal
import scipy.stats
import statsmodels
from statsmodels.stats.diagnostic import acorr_ljungbox, normal_ad

FS = 500.0
rng = np.random.default_rng(7)
n = 600
t = np.arange(n) / FS
# Offset + white noise + a 50 Hz tone + a slow ramp: every Welch step matters.
signal = 300.0 + rng.normal(0.0, 0.15, n) + 0.1 * np.sin(2 * np.pi * 50.0 * t) + 0.02 * t
signal = np.round(signal, 4)
heavy = np.round(rng.standard_t(4, 300) * 0.2, 4)


def welch_case(x, nperseg):
    with warnings.catch_warnings():
        # nperseg > len(x) is the point of one case: scipy caps it and warns.
        warnings.simplefilter("ignore", UserWarning)
        f, p = scipy.signal.welch(
            x, fs=FS, window="hann", nperseg=nperseg, noverlap=min(nperseg, len(x)) // 2,
            detrend="constant", return_onesided=True, scaling="density",
        )
    return {
        "n": len(x), "nperseg": nperseg, "bins": len(f), "last_freq_hz": float(f[-1]),
        "psd": [float(f"{v:.12g}") for v in p],
    }


def tests_case(x):
    k2 = scipy.stats.normaltest(x)
    jb = scipy.stats.jarque_bera(x)
    with warnings.catch_warnings():
        # Only the statistic is used; the p-value comes from statsmodels.
        warnings.simplefilter("ignore", FutureWarning)
        ad = scipy.stats.anderson(x, dist="norm")
    ad_sm, ad_p = normal_ad(x)
    lb = acorr_ljungbox(x, lags=[20], return_df=True)
    return {
        "skewness": float(scipy.stats.skew(x)),
        "excess_kurtosis": float(scipy.stats.kurtosis(x)),
        "k2": float(k2.statistic), "k2_p": float(k2.pvalue),
        "jb": float(jb.statistic), "jb_p": float(jb.pvalue),
        "ad": float(ad.statistic), "ad_statsmodels": float(ad_sm), "ad_p": float(ad_p),
        "ljung_box_20": float(lb["lb_stat"].iloc[0]), "ljung_box_20_p": float(lb["lb_pvalue"].iloc[0]),
    }


out = {
    "generator": f"make_reference.py with numpy {np.__version__}, scipy {scipy.__version__}, "
                 f"statsmodels {statsmodels.__version__}",
    "fs_hz": FS,
    "signal": [float(v) for v in signal],
    "welch": [welch_case(signal, 256), welch_case(signal, 255), welch_case(signal[:300], 4096)],
    "tests_signal": tests_case(signal - np.mean(signal)),
    "heavy": [float(v) for v in heavy],
    "tests_heavy": tests_case(heavy),
}
path = pathlib.Path(__file__).with_name("welch_reference.json")
path.write_text(json.dumps(out, separators=(",", ":")) + "\n")
print(f"wrote {path} ({path.stat().st_size} bytes)")
