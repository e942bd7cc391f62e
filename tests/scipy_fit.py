#!/usr/bin/env python3
"""Independent reference calibration: the pair-unit model (armcmm::model's documentation), vectorised in numpy
(4x4 homogeneous matrices, exactly as printed there), fitted with scipy.optimize.least_squares.

Shares no code with armcmm. Usage:

    scipy_fit.py NOMINAL.yaml POINTS.csv [--holdout TRUTH.csv] [--repeat N]

NOMINAL.yaml: only its `parameters:` block is read (name: value lines). POINTS.csv: header
theta0,theta1,alpha1,theta2,alpha2,theta3,x,y,z (rad, m). TRUTH.csv: same header, noise-free
positions of fresh poses. Prints one JSON object: the fitted parameters, the training RMS,
the held-out RMS (m) against TRUTH.csv, the number of function evaluations and the time of
the fit alone (least_squares call: best and median of --repeat runs, s).
"""
import json
import sys
import time

import numpy as np
from scipy.optimize import least_squares

NAMES = (
    [f"d{i}" for i in range(4)]
    + [f"r{i}" for i in range(4)]
    + [f"s{i}" for i in range(4)]
    + [f"a{i}" for i in range(4)]
    + [f"theta_offset{i}" for i in range(4)]
    + [f"alpha_offset{i}" for i in range(4)]
)
COLUMNS = ["theta0", "theta1", "alpha1", "theta2", "alpha2", "theta3", "x", "y", "z"]


def read_nominal(path):
    values, inside = {}, False
    with open(path) as f:
        for line in f:
            text = line.split("#", 1)[0].rstrip()
            if not text.strip():
                continue
            if not text.startswith(" "):
                inside = text.strip() == "parameters:"
                continue
            if inside:
                name, value = text.strip().split(":", 1)
                values[name.strip()] = float(value)
    return np.array([values[n] for n in NAMES])


def read_points(path):
    rows = [l for l in open(path) if l.strip() and not l.startswith("#")]
    header = [h.strip() for h in rows[0].split(",")]
    data = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    return data[:, [header.index(c) for c in COLUMNS]]


def unit(r, d, th, a, s, al):
    """The pair-unit matrix for arrays of angles th, al (N,) -> (N,4,4)."""
    n = th.shape[0]
    ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
    m = np.zeros((n, 4, 4))
    m[:, 0, 0] = ct
    m[:, 0, 1] = -st * ca
    m[:, 0, 2] = st * sa
    m[:, 0, 3] = a * ct + s * st
    m[:, 1, 0] = st
    m[:, 1, 1] = ct * ca
    m[:, 1, 2] = -ct * sa
    m[:, 1, 3] = a * st - s * ct - r
    m[:, 2, 1] = sa
    m[:, 2, 2] = ca
    m[:, 2, 3] = d
    m[:, 3, 3] = 1.0
    return m


def positions(p, q):
    d, r, s, a, tho, alo = p[0:4], p[4:8], p[8:12], p[12:16], p[16:20], p[20:24]
    n = q.shape[0]
    t0 = q[:, 0] + tho[0]
    c0, s0 = np.cos(t0), np.sin(t0)
    base = np.zeros((n, 4, 4))
    base[:, 0, 1] = s0
    base[:, 0, 2] = c0
    base[:, 0, 3] = -r[0] * c0
    base[:, 1, 1] = -c0
    base[:, 1, 2] = s0
    base[:, 1, 3] = -r[0] * s0
    base[:, 2, 0] = 1.0
    base[:, 2, 3] = a[0]
    base[:, 3, 3] = 1.0
    u1 = unit(r[1], d[1], q[:, 1] + tho[1], a[1], s[1], q[:, 2] + alo[1])
    u2 = unit(r[2], d[2], q[:, 3] + tho[2], a[2], s[2], q[:, 4] + alo[2])
    u3 = unit(r[3], d[3], q[:, 5] + tho[3], a[3], s[3], np.zeros(n))
    m = base @ u1 @ u2 @ u3
    return m[:, 0:3, 3]


def main(argv):
    nominal = read_nominal(argv[1])
    pts = read_points(argv[2])
    holdout = None
    repeat = 1
    i = 3
    while i < len(argv):
        if argv[i] == "--holdout":
            holdout = read_points(argv[i + 1])
            i += 2
        elif argv[i] == "--repeat":
            repeat = int(argv[i + 1])
            i += 2
        else:
            raise SystemExit(f"unknown argument {argv[i]}")
    q, ref = pts[:, :6], pts[:, 6:9]

    def residuals(p):
        return (positions(p, q) - ref).ravel()

    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        # Trust-region reflective with Jacobian-based scaling, finite differences and
        # scipy's default tolerances: the usual scipy fit. The 24 parameters include
        # dependent ones; TRF's SVD-based steps handle the rank deficiency, and
        # predictions do not depend on which member of an equivalence class it lands on.
        res = least_squares(residuals, nominal, method="trf", x_scale="jac")
        times.append(time.perf_counter() - t)
    out = {
        "parameters": dict(zip(NAMES, map(float, res.x))),
        "rms": float(np.sqrt(np.mean(np.sum((positions(res.x, q) - ref) ** 2, axis=1)))),
        "nfev": int(res.nfev),
        "fit_s": min(times),
        "fit_median_s": float(np.median(times)),
        "status": int(res.status),
    }
    if holdout is not None:
        e = positions(res.x, holdout[:, :6]) - holdout[:, 6:9]
        out["holdout_rms"] = float(np.sqrt(np.mean(np.sum(e ** 2, axis=1))))
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv)
