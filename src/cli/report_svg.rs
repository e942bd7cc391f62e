//! A hand-written SVG picture of a calibration: the convergence curve (best RMS against
//! model evaluations, both logarithmic) and the per-point residuals before and after.

use armcmm::calib::Report;
use std::fmt::Write as _;

const W: f64 = 900.0;
const PANEL_H: f64 = 300.0;
const LEFT: f64 = 80.0;
const RIGHT: f64 = 20.0;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// log10 of a positive value, clamped so zero residuals still plot.
fn lg(x: f64) -> f64 {
    x.max(1e-18).log10()
}

/// Logarithmic axis ticks (powers of ten) between `lo` and `hi` (log10 values).
fn decades(lo: f64, hi: f64) -> Vec<i32> {
    let (a, b) = (lo.floor() as i32, hi.ceil() as i32);
    let step = ((b - a) / 8).max(1);
    (a..=b).step_by(step as usize).collect()
}

fn axis_y(out: &mut String, top: f64, lo: f64, hi: f64, label: &str) {
    let y = |v: f64| top + PANEL_H - (v - lo) / (hi - lo) * PANEL_H;
    for d in decades(lo, hi) {
        let v = d as f64;
        if v < lo || v > hi {
            continue;
        }
        let _ = writeln!(
            out,
            r##"<line x1="{LEFT}" x2="{}" y1="{y:.1}" y2="{y:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" font-size="11" text-anchor="end">1e{d}</text>"##,
            W - RIGHT,
            LEFT - 6.0,
            y(v) + 4.0,
            y = y(v)
        );
    }
    let _ = writeln!(
        out,
        r##"<text x="16" y="{:.1}" font-size="12" transform="rotate(-90 16 {:.1})" text-anchor="middle">{}</text>"##,
        top + PANEL_H / 2.0,
        top + PANEL_H / 2.0,
        esc(label)
    );
}

/// The SVG document.
pub fn render(r: &Report) -> String {
    let mut out = String::new();
    let total_h = 2.0 * PANEL_H + 170.0;
    let _ = writeln!(
        out,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{total_h}" viewBox="0 0 {W} {total_h}" font-family="sans-serif">"##
    );
    let _ = writeln!(out, r##"<rect width="100%" height="100%" fill="white"/>"##);
    let _ = writeln!(
        out,
        r##"<text x="{LEFT}" y="22" font-size="15">armcmm calibration, method {}: RMS {:.4} mm → {:.4} mm, cross-validated {:.4} mm</text>"##,
        r.method,
        r.rms_before * 1e3,
        r.rms_after * 1e3,
        r.rms_validation * 1e3
    );

    // Panel 1: convergence.
    let top = 45.0;
    let pts: Vec<(f64, f64)> = r
        .history
        .iter()
        .map(|h| (lg(h.evaluations.max(1) as f64), lg(h.rms)))
        .collect();
    let (xlo, xhi) = pts
        .iter()
        .fold((0.0f64, 1.0f64), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (mut ylo, mut yhi) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    if !(ylo.is_finite() && yhi.is_finite()) || yhi - ylo < 1.0 {
        ylo = ylo.min(yhi) - 0.5;
        yhi = ylo + 1.5;
        if !ylo.is_finite() {
            ylo = -6.0;
            yhi = -2.0;
        }
    }
    axis_y(&mut out, top, ylo, yhi, "best RMS E (m)");
    let xs = |v: f64| LEFT + (v - xlo) / (xhi - xlo).max(1e-9) * (W - LEFT - RIGHT);
    let ys = |v: f64| top + PANEL_H - (v - ylo) / (yhi - ylo) * PANEL_H;
    for d in decades(xlo, xhi) {
        let v = d as f64;
        if v < xlo || v > xhi {
            continue;
        }
        let _ = writeln!(
            out,
            r##"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle">1e{d}</text>"##,
            xs(v),
            top + PANEL_H + 15.0
        );
    }
    let _ = writeln!(
        out,
        r##"<text x="{:.1}" y="{:.1}" font-size="12" text-anchor="middle">model evaluations (convergence of the final fit)</text>"##,
        LEFT + (W - LEFT - RIGHT) / 2.0,
        top + PANEL_H + 32.0
    );
    let mut path = String::new();
    for (i, (x, y)) in pts.iter().enumerate() {
        let _ = write!(
            path,
            "{}{:.1},{:.1} ",
            if i == 0 { "M" } else { "L" },
            xs(*x),
            ys(*y)
        );
    }
    let _ = writeln!(
        out,
        r##"<rect x="{LEFT}" y="{top}" width="{}" height="{PANEL_H}" fill="none" stroke="#888"/><path d="{path}" fill="none" stroke="#1f77b4" stroke-width="2"/>"##,
        W - LEFT - RIGHT
    );

    // Panel 2: residuals per point, before (grey) and after (blue); outliers in red.
    let top = top + PANEL_H + 60.0;
    let n = r.residuals_before.len().max(1);
    let all = r.residuals_before.iter().chain(r.residuals_after.iter());
    let (mut lo, mut hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(lg(*v)), b.max(lg(*v)))
    });
    if !(lo.is_finite() && hi.is_finite()) || hi - lo < 1.0 {
        lo = hi.min(lo) - 1.0;
        hi = lo + 2.0;
    }
    lo = lo.floor();
    hi = hi.ceil();
    axis_y(&mut out, top, lo, hi, "residual |P_A − P| (m)");
    let bw = (W - LEFT - RIGHT) / n as f64;
    let yv = |v: f64| top + PANEL_H - (lg(v) - lo) / (hi - lo) * PANEL_H;
    for i in 0..r.residuals_before.len() {
        let x = LEFT + i as f64 * bw;
        let before = r.residuals_before[i];
        let after = r.residuals_after.get(i).cloned().unwrap_or(f64::NAN);
        let outlier = r.outliers.contains(&i);
        let _ = writeln!(
            out,
            r##"<rect x="{:.2}" y="{:.1}" width="{:.2}" height="{:.1}" fill="#bbb"><title>point {i}: before {before:.3e} m</title></rect>"##,
            x,
            yv(before),
            (bw * 0.45).max(0.5),
            (top + PANEL_H - yv(before)).max(0.0)
        );
        let _ = writeln!(
            out,
            r##"<rect x="{:.2}" y="{:.1}" width="{:.2}" height="{:.1}" fill="{}"><title>point {i}: after {after:.3e} m{}</title></rect>"##,
            x + bw * 0.45,
            yv(after),
            (bw * 0.45).max(0.5),
            (top + PANEL_H - yv(after)).max(0.0),
            if outlier { "#d62728" } else { "#1f77b4" },
            if outlier { " (outlier)" } else { "" }
        );
    }
    let _ = writeln!(
        out,
        r##"<rect x="{LEFT}" y="{top}" width="{}" height="{PANEL_H}" fill="none" stroke="#888"/>"##,
        W - LEFT - RIGHT
    );
    let _ = writeln!(
        out,
        r##"<text x="{:.1}" y="{:.1}" font-size="12" text-anchor="middle">control point (grey: nominal, blue: calibrated, red: outlier)</text>"##,
        LEFT + (W - LEFT - RIGHT) / 2.0,
        top + PANEL_H + 20.0
    );
    out.push_str("</svg>\n");
    out
}
