"""A bundled bench recording beside the gear model at the same operating point.

Reads data/light_2304rpm_153nm_dcf.wav, plots the order spectrum of its pinion-bearing
accelerometer, simulates the model at the recording's speed and drive torque, puts the order
spectrum of the model's mesh acceleration (the same analysis code, through
Recording.from_arrays) on the same axes, diagnoses the recording, and writes the figure.

    python python/examples/order_spectrum.py [out.png]

Run from the repository root (the recording is read from data/). Without a display, set
MPLBACKEND=Agg.
"""

import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import axlediag

REPO = Path(__file__).resolve().parents[2]
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("order_spectrum.png")

# 1. The recording and its features (10 s, 11 channels at 4 kHz, sidecar channel map).
rec = axlediag.read_recording(REPO / "data" / "light_2304rpm_153nm_dcf.wav")
feats = axlediag.analyze(rec)
op = feats["operating_point"]
speed_rpm = op["speed_rpm_mean"]
# The drive torque: the torque channel's mean over the first drive segment of the cycle.
seg = next(s for s in op["torque"]["segments"] if s["regime"] == "drive")
i0, i1 = (round(t * rec.sample_rate_hz) for t in (seg["t_start_s"], seg["t_end_s"]))
drive_nm = float(np.mean(rec[op["torque"]["channel"]][i0:i1]))
bench = feats.order_spectra["acc_pinion"]
print(f"{rec}: {speed_rpm:.1f} rpm, drive torque {drive_nm:.1f} N·m")

# 2. The model at the same operating point: 2 s under constant drive torque, every 10th step
# kept (20 kHz); the second second is past the transient.
run = axlediag.simulate(speed_rpm=speed_rpm, torque_nm=drive_nm, duration_s=2.0, decimate=10)
d = run["descriptors"]
lyap = d["lyapunov_per_s"]
print(
    f"model: {d['regime_label']}, {len(d['poincare'])} Poincaré points, "
    f"λ1 = {lyap:.1f} 1/s" if lyap is not None else f"model: {d['regime_label']}"
)
steady = run["t_s"] >= run["transient_s"]
model_rec = axlediag.Recording.from_arrays(
    {"mesh_acc": run["xddot_m_s2"][steady], "torque_in": run["torque_in_nm"][steady]},
    run["sample_rate_hz"],
    kinds={"torque_in": "torque"},
)
# No tacho in a simulation: the speed is found from the mesh family around the hint.
model = axlediag.analyze(model_rec, speed_rpm=speed_rpm).order_spectra["mesh_acc"]

# 3. The diagnosis (its signature library is built once, then read from the cache).
verdict = axlediag.diagnose(rec)["verdict"]
print(f"diagnosis: {verdict['summary']}")

# 4. Both order spectra in dB re their own largest line: bench and model differ by the
# housing's transfer path and the bench's noise, not in which orders carry the energy.
mesh = feats["kinematics"]["z_pinion"]


def db_re_peak(s):
    order, amp = np.asarray(s["order"]), np.asarray(s["amplitude"])
    keep = order <= 5.5 * mesh
    order, amp = order[keep], amp[keep]
    return order, 20 * np.log10(np.maximum(amp / amp.max(), 1e-6))


fig, ax = plt.subplots(figsize=(9, 4.8), dpi=110)
for s, label, style in (
    (bench, "bench: acc_pinion", dict(color="tab:blue", lw=0.7, alpha=0.8)),
    (model, "model: mesh acceleration ẍ", dict(color="tab:red", lw=1.4)),
):
    ax.plot(*db_re_peak(s), label=label, **style)
for k in range(1, 6):
    ax.axvline(k * mesh, color="grey", lw=0.6, ls=":")
ax.set_xlabel("order (re pinion)")
ax.set_ylabel("amplitude, dB re largest line")
ax.set_xlim(0, 5.5 * mesh)
ax.set_ylim(-100, 5)
ax.set_title(
    f"{Path(rec.source).name}: "
    f"{speed_rpm:.0f} rpm, {drive_nm:.0f} N·m — model {d['regime_label']}\n"
    f"diagnosis: {verdict['summary']}",
    fontsize=9,
)
ax.legend(loc="upper right")
fig.tight_layout()
fig.savefig(out)
print(f"wrote {out}")
