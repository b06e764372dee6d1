#!/usr/bin/env python3
"""Peer reference values for the axlediag dsp tests -> tests/fixtures/peer_refs.json.

Setup:  pip install numpy scipy PyWavelets
Run:    python3 tools/peer_refs.py            (from the crate root)
        python3 tools/peer_refs.py --filters-rs > src/dsp/wavelet_filters.rs && cargo fmt

Every array is written with Python's float repr (round-trips exactly). The signals themselves are
stored in the JSON so the Rust tests never regenerate them.

Amplitude-spectrum calibration applied here (and identically in axlediag::dsp::spectrum):
    w  = scipy.signal.get_window(name, N)          # periodic (fftbins=True), scipy's default
    x' = x - mean(x) if detrend == 'mean' else x
    X  = np.fft.rfft(x' * w)
    A  = |X| / sum(w)                               # = |X| / (N * coherent gain)
    A[1:] *= 2, except the Nyquist bin when N is even (A[N/2] stays |X|/sum(w))
"""
import json
import os
import sys

import numpy as np
import pywt
import scipy
import scipy.signal as sig
import scipy.stats as st

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "tests", "fixtures", "peer_refs.json")

FS_HZ = 4000.0
WINDOWS = {"rectangular": "boxcar", "hann": "hann", "flattop": "flattop"}


def arr(a):
    return [float(v) for v in np.asarray(a, dtype=float).ravel()]


def amplitude_spectrum(x, window, detrend):
    x = np.asarray(x, dtype=float)
    n = len(x)
    w = sig.get_window(WINDOWS[window], n)
    if detrend == "mean":
        x = x - x.mean()
    spec = np.fft.rfft(x * w)
    amp = np.abs(spec) / w.sum()
    amp[1:] *= 2.0
    if n % 2 == 0:
        amp[-1] /= 2.0
    return np.fft.rfftfreq(n, 1.0 / FS_HZ), amp


def filters_rs():
    """Source of src/dsp/wavelet_filters.rs: db1-db10 dec_lo with repr precision."""
    v = pywt.__version__
    lines = [
        "//! Daubechies db1–db10 decomposition low-pass filters (owns the coefficient tables only).",
        "//!",
        f"//! Values are `pywt.Wavelet('dbN').dec_lo` from PyWavelets {v}, printed with Python's",
        "//! float `repr` (round-trips exactly) by `python3 tools/peer_refs.py --filters-rs`. The",
        "//! high-pass `dec_hi` follows from the QMF relation in [`super::wavelet::Wavelet::dec_hi`].",
        "",
        "// Verbatim peer values: db1's 1/sqrt(2) stays the literal PyWavelets prints.",
        "#![allow(clippy::approx_constant, clippy::excessive_precision)]",
        "",
    ]
    for k in range(1, 11):
        lo = pywt.Wavelet(f"db{k}").dec_lo
        lines.append(f"/// db{k} decomposition low-pass filter ({len(lo)} taps, PyWavelets {v} `dec_lo`).")
        lines.append(f"pub const DB{k}_DEC_LO: [f64; {len(lo)}] = [")
        lines += [f"    {float(c)!r}," for c in lo]
        lines += ["];", ""]
    return "\n".join(lines).rstrip() + "\n"


def main():
    rng = np.random.default_rng(12345)
    noise = rng.standard_normal(1000)
    t = np.arange(1024) / FS_HZ
    chirp = sig.chirp(t, 50.0, t[-1], 900.0)
    sine_amp, sine_hz, sine_dc = 1.7, 312.0, 0.2  # 312 Hz = bin 78 of N = 1000 at 4 kHz
    ts = np.arange(1000) / FS_HZ
    sine = sine_dc + sine_amp * np.sin(2 * np.pi * sine_hz * ts + 0.3)
    signals = {"noise": noise, "chirp": chirp, "sine": sine}

    out = {
        "generator": "tools/peer_refs.py",
        "versions": {"numpy": np.__version__, "scipy": scipy.__version__, "pywt": pywt.__version__},
        "fs_hz": FS_HZ,
        "signals": {k: arr(v) for k, v in signals.items()},
        "sine": {"amplitude": sine_amp, "freq_hz": sine_hz, "dc": sine_dc},
    }

    # Amplitude spectra (np.fft.rfft, calibration in the module docstring).
    spectra = []
    for name, x in signals.items():
        for window in WINDOWS:
            for detrend in ("none", "mean"):
                f, a = amplitude_spectrum(x, window, detrend)
                spectra.append({"signal": name, "window": window, "detrend": detrend,
                                "freq_hz": arr(f), "amplitude": arr(a)})
    out["amplitude_spectra"] = spectra

    # Welch PSD, scipy.signal.welch(scaling='density', average='mean').
    welch = []
    cases = [("noise", "hann", 256, 128, "constant"), ("chirp", "hann", 256, 128, "constant"),
             ("sine", "hann", 256, 128, "constant"), ("noise", "flattop", 200, 50, False),
             ("chirp", "boxcar", 100, 0, "constant")]
    for name, window, nperseg, noverlap, detrend in cases:
        f, p = sig.welch(signals[name], fs=FS_HZ, window=window, nperseg=nperseg,
                         noverlap=noverlap, detrend=detrend, scaling="density", average="mean")
        welch.append({"signal": name, "window": {"boxcar": "rectangular"}.get(window, window),
                      "segment_len": nperseg, "overlap": noverlap,
                      "detrend": "mean" if detrend == "constant" else "none",
                      "freq_hz": arr(f), "density": arr(p)})
    out["welch"] = welch

    # Statistics: population moments (bias=True); kurtosis Pearson (fisher=False).
    stats = {}
    for name, x in signals.items():
        stats[name] = {
            "mean": float(np.mean(x)),
            "rms": float(np.sqrt(np.mean(x ** 2))),
            "peak": float(np.max(np.abs(x))),
            "peak_to_peak": float(np.ptp(x)),
            "crest_factor": float(np.max(np.abs(x)) / np.sqrt(np.mean(x ** 2))),
            "skewness": float(st.skew(x, bias=True)),
            "kurtosis": float(st.kurtosis(x, fisher=False, bias=True)),
        }
    out["stats"] = stats

    # Hilbert envelope, |scipy.signal.hilbert(x)|; an odd length too.
    env = {}
    for name, x in [("noise", noise), ("chirp", chirp), ("noise_odd", noise[:999])]:
        env[name] = {"len": len(x), "envelope": arr(np.abs(sig.hilbert(x)))}
    out["hilbert_envelope"] = env

    # Daubechies filters.
    filters = {}
    for k in range(1, 11):
        w = pywt.Wavelet(f"db{k}")
        filters[f"db{k}"] = {"dec_lo": arr(w.dec_lo), "dec_hi": arr(w.dec_hi)}
    out["filters"] = filters

    # Single-level pywt.dwt on short and odd lengths (incl. signal shorter than the filter).
    dwt = []
    for n in (1, 5, 10, 37, 64):
        x = noise[:n]
        for k in range(1, 11):
            for mode in ("periodization", "symmetric"):
                ca, cd = pywt.dwt(x, f"db{k}", mode=mode)
                dwt.append({"len": n, "wavelet": f"db{k}", "mode": mode,
                            "approx": arr(ca), "detail": arr(cd)})
    out["dwt"] = dwt
    out["dwt_max_level"] = [
        {"len": n, "wavelet": f"db{k}", "max_level": pywt.dwt_max_level(n, pywt.Wavelet(f"db{k}").dec_len)}
        for n in (1, 2, 3, 6, 7, 8, 13, 14, 15, 100, 1000, 1024) for k in range(1, 11)]

    # Wavelet packets: node coefficients stored once per path (from the natural order); each
    # order stores its path list and node energies (sum of squares). Freq-order nodes are checked
    # here to hold the same data as the natural-order nodes of the same path.
    packets = []
    for name in ("noise", "chirp"):
        x = signals[name]
        for wname in ("db2", "db4", "db8"):
            for mode in ("periodization", "symmetric"):
                wp = pywt.WaveletPacket(x, wname, mode=mode)
                entry = {"signal": name, "wavelet": wname, "mode": mode, "maxlevel": wp.maxlevel,
                         "levels": []}
                for level in range(1, 5):
                    nat = wp.get_level(level, "natural")
                    frq = wp.get_level(level, "freq")
                    by_path = {n.path: n.data for n in nat}
                    for n in frq:
                        assert np.array_equal(by_path[n.path], n.data)
                    entry["levels"].append({
                        "level": level,
                        "coefficients": {p: arr(d) for p, d in by_path.items()},
                        "natural": {"paths": [n.path for n in nat],
                                    "energies": [float(np.sum(n.data ** 2)) for n in nat]},
                        "freq": {"paths": [n.path for n in frq],
                                 "energies": [float(np.sum(n.data ** 2)) for n in frq]},
                    })
                packets.append(entry)
    out["packets"] = packets

    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as fh:
        json.dump(out, fh, separators=(",", ":"))
    print(f"wrote {os.path.normpath(OUT)} ({os.path.getsize(OUT) / 1e6:.2f} MB)", out["versions"])


if __name__ == "__main__":
    if "--filters-rs" in sys.argv[1:]:
        sys.stdout.write(filters_rs())
    else:
        main()
