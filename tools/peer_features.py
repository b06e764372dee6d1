#!/usr/bin/env python3
"""Peer timing for benches/features.rs: the same feature set, computed with numpy + scipy +
PyWavelets, on a recording built the same way (60 s, 11 channels, 4 kHz, paper bench layout:
3 accelerometers, 3 torque, 4 microphones, 1 TTL tacho at 1 pulse/rev, 2000 rpm, Z1 = 9, Z2 = 43).

Per non-tacho channel: stats (mean, rms, peak, p2p, crest, skewness, Pearson kurtosis), angular
resampling to equal pinion angles (PCHIP angle curve through the tacho revolution times, cubic
spline of the signal), Hann order spectrum and the named orders, envelope of the mesh band (orders
Z1 +- 4.5) at pinion order 1, TSA with FM0/FM4/M6A/M8A/ER/SLF, wavelet-packet energy fractions
(db4, level 3, periodization, 'freq'), and the mean Hann amplitude spectrum of 4096-sample frames.

Run:  python3 tools/peer_features.py        (prints the median of 10 timed runs, in ms)
Versions used for the numbers in docs/analyze.md are printed first.
"""

import time

import numpy as np
import pywt
import scipy
from scipy import signal, stats
from scipy.interpolate import CubicSpline, PchipInterpolator

FS = 4000.0
DUR_S = 60.0
RPM = 2000.0
Z1, Z2 = 9, 43


def recording():
    n = int(FS * DUR_S)
    t = np.arange(n) / FS
    f = RPM / 60.0
    ph = 2 * np.pi * f * t
    rng = np.random.default_rng(1)
    kinds = ["acc"] * 3 + ["torque"] * 3 + ["mic"] * 4 + ["tacho"]
    chans = []
    for k in kinds:
        if k == "tacho":
            chans.append(np.where((f * t) % 1.0 < 0.25, 5.0, 0.0))
        elif k == "torque":
            chans.append(200 + 4 * np.sin(2 * ph) + rng.uniform(-0.5, 0.5, n))
        else:
            chans.append(np.sin(9 * ph) + 0.4 * np.sin(18 * ph + 1) + 0.1 * np.sin(27 * ph)
                         + 0.2 * np.sin(ph + 2) + 0.1 * rng.uniform(-0.5, 0.5, n))
    return kinds, chans


def rev_times(tacho):
    lo, hi = np.percentile(tacho, [1, 99])
    mid = lo + 0.5 * (hi - lo)
    i = np.nonzero((tacho[:-1] < mid) & (tacho[1:] >= mid))[0]
    frac = (mid - tacho[i]) / (tacho[i + 1] - tacho[i])
    return (i + frac) / FS


def features(kinds, chans):
    revs_t = rev_times(chans[-1])
    nrev = len(revs_t) - 1
    speed = 60.0 * nrev / (revs_t[-1] - revs_t[0])
    spr = 1 << int(np.ceil(np.log2(max(FS / (speed / 60.0), 8 * Z1 + 16, 64))))
    theta = PchipInterpolator(revs_t, np.arange(len(revs_t)))
    time_at = PchipInterpolator(np.arange(len(revs_t)), revs_t)
    grid_t = time_at(np.arange(nrev * spr) / spr)
    t = np.arange(len(chans[0])) / FS
    out = []
    named = {"pinion_1x": 1, "pinion_2x": 2, "gear_1x": Z1 / Z2, "mesh_0.5x": 0.5 * Z1,
             **{f"mesh_{h}x": h * Z1 for h in range(1, 5)},
             **{f"mesh_1x_sb{s:+d}": Z1 + s for s in (-2, -1, 1, 2)}}
    frame = 4096
    win = signal.windows.hann(frame, sym=False)
    for kind, x in zip(kinds, chans):
        if kind == "tacho":
            continue
        f = {"mean": x.mean(), "rms": np.sqrt(np.mean(x * x)), "peak": np.abs(x).max(),
             "p2p": np.ptp(x)}
        f["crest"] = f["peak"] / f["rms"]
        f["skew"] = stats.skew(x)
        f["kurtosis"] = stats.kurtosis(x, fisher=False)
        ang = CubicSpline(t, x)(grid_t)
        w = signal.windows.hann(len(ang), sym=False)
        spec = 2 * np.abs(np.fft.rfft(ang * w)) / w.sum()
        f["orders"] = {k: spec[int(round(o * nrev))] for k, o in named.items()}
        # Envelope around the mesh order on the angle signal.
        X = np.fft.rfft(ang)
        o = np.arange(len(X)) / nrev
        X[(o < Z1 - 4.5) | (o > Z1 + 4.5)] = 0
        env = np.abs(signal.hilbert(np.fft.irfft(X, len(ang))))
        env -= env.mean()
        f["env_1x"] = (2 * np.abs(np.fft.rfft(env * w)) / w.sum())[nrev]
        # TSA and gear metrics.
        tsa = ang.reshape(nrev, spr).mean(0)
        T = np.fft.rfft(tsa)
        k = np.arange(len(T))
        mesh = (k % Z1 == 0) & (k > 0)
        reg_mask = mesh | (k == 1) | (k == 2)
        reg = np.fft.irfft(np.where(reg_mask, T, 0), spr)
        res = tsa - tsa.mean() - reg
        sb = np.zeros_like(mesh)
        for h in np.nonzero(mesh)[0]:
            for j in (h - 1, h + 1):
                if 0 < j < len(T):
                    sb[j] = True
        d = np.fft.irfft(np.where(~(reg_mask | sb) & (k > 0), T, 0), spr)
        dd = d - d.mean()
        s2 = np.sum(dd**2)
        amps = 2 * np.abs(T) / spr
        f["fm0"] = np.ptp(tsa) / amps[mesh].sum()
        f["fm4"] = spr * np.sum(dd**4) / s2**2
        f["m6a"] = spr**2 * np.sum(dd**6) / s2**3
        f["m8a"] = spr**3 * np.sum(dd**8) / s2**4
        f["er"] = np.sqrt(np.mean(d**2)) / np.sqrt(np.mean(reg**2))
        f["slf"] = (amps[Z1 - 1] + amps[Z1 + 1]) / tsa.std()
        f["na4_res_var"] = res.var()
        # Wavelet packets.
        wp = pywt.WaveletPacket(x - x.mean(), "db4", mode="periodization", maxlevel=3)
        e = np.array([np.sum(nd.data**2) for nd in wp.get_level(3, "freq")])
        f["wavelet"] = e / e.sum()
        # Mean amplitude spectrum of 50 %-overlapping Hann frames.
        fr = np.lib.stride_tricks.sliding_window_view(x, frame)[:: frame // 2]
        f["spectrum"] = (2 * np.abs(np.fft.rfft((fr - fr.mean(1, keepdims=True)) * win, axis=1))
                         / win.sum()).mean(0)
        out.append(f)
    return speed, out


def main():
    print(f"numpy {np.__version__}, scipy {scipy.__version__}, PyWavelets {pywt.__version__}")
    kinds, chans = recording()
    speed, feats = features(kinds, chans)
    print(f"speed {speed:.3f} rpm; acc mesh_1x {feats[0]['orders']['mesh_1x']:.5f}, "
          f"FM4 {feats[0]['fm4']:.3f}, kurtosis {feats[0]['kurtosis']:.4f}")
    times = []
    for _ in range(10):
        t0 = time.perf_counter()
        features(kinds, chans)
        times.append(time.perf_counter() - t0)
    print(f"peer features, 60 s x 11 ch x 4 kHz: median {1e3 * np.median(times):.1f} ms "
          f"(min {1e3 * min(times):.1f}, max {1e3 * max(times):.1f}) over {len(times)} runs")


if __name__ == "__main__":
    main()
