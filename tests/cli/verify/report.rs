//! The HTML report as headless Chromium renders it.

use super::*;

/// Headless Chromium: `ARMCMM_CHROMIUM`, else the Debian package's `/usr/bin/chromium`.
fn chromium() -> PathBuf {
    let exe = std::env::var_os("ARMCMM_CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    assert!(
        exe.exists(),
        "{} not found: the report's browser test needs Chromium (Debian package `chromium`, or set ARMCMM_CHROMIUM)",
        exe.display()
    );
    exe
}

/// The text a reader sees: the DOM without its style sheet and tags, entities decoded.
fn visible_text(dom: &str) -> String {
    let dom = match (dom.find("<style"), dom.find("</style>")) {
        (Some(a), Some(b)) if b > a => format!("{}{}", &dom[..a], &dom[b + 8..]),
        _ => dom.to_string(),
    };
    let mut out = String::with_capacity(dom.len());
    let mut in_tag = false;
    for ch in dom.chars() {
        match ch {
            '<' => in_tag = true,
            '>' if in_tag => {
                in_tag = false;
                out.push(' ');
            }
            _ if !in_tag => out.push(ch),
            _ => {}
        }
    }
    out.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&nbsp;", " ")
        .replace("&amp;", "&")
}

fn chromium_run(exe: &Path, dir: &Path, extra: &[&str], page: &Path) -> Output {
    let profile = dir.join(format!("profile-{}", extra.len()));
    std::fs::create_dir_all(&profile).expect("profile dir");
    std::process::Command::new(exe)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .arg(format!("file://{}", page.display()))
        .current_dir(dir)
        .output()
        .expect("run chromium")
}

#[test]
fn the_report_renders_in_headless_chromium_with_every_figure() {
    let dir = common::temp_dir("verify-report");
    let nom = nominal();
    let t = calib_support::truth(&nom, 0.5, 97);
    let s = session(&dir, &t, 98);
    let cal = dir.join("cal.yaml");
    write_cal(&cal, &t);
    let page = dir.join("report.html");
    let d = format!("{SPHERE_D:?}");
    let pd = format!("{PROBE_D:?}");
    let mut a = session_args(&cal, &s, &d, &pd);
    for m in [
        "--mpe-spat",
        "3e-5",
        "--mpe-e",
        "3e-5",
        "--mpe-p-size",
        "3e-5",
        "--mpe-p-form",
        "3e-6",
        "--mpe-l-dia",
        "3e-5",
        "--json",
        "--conditions",
        "20.0 °C ± 0.5 °C; arm on its granite plate",
        "--report",
    ] {
        a.push(os(m));
    }
    a.push(page.as_os_str());
    let o = verify(&a);
    assert_eq!(
        o.status.code(),
        Some(3),
        "p_form fails its MPE: {}",
        stderr(&o)
    );
    let j = json(&o);
    let html = std::fs::read_to_string(&page).expect("report written");

    // Self-contained: no script, no request leaves the page.
    for banned in [
        "<script",
        "src=\"http",
        "href=\"http",
        "url(http",
        "@import",
    ] {
        assert!(!html.contains(banned), "report contains {banned}");
    }
    assert!(html.matches("<svg").count() >= 4, "a plot per test");
    // The data's hashes, as sha256sum would print them.
    for p in [&cal, &s.seats, &s.lengths, &s.sphere] {
        let hash = j["files"]
            .as_array()
            .expect("files")
            .iter()
            .find(|x| x["path"] == p.display().to_string())
            .and_then(|x| x["sha256"].as_str())
            .expect("hash of each file")
            .to_string();
        assert_eq!(hash.len(), 64);
        assert!(html.contains(&hash), "{} hash in the page", p.display());
    }

    let exe = chromium();
    // The text as the browser lays it out: every figure with its value and verdict.
    let dom = chromium_run(&exe, &dir, &["--dump-dom"], &page);
    assert!(dom.status.success(), "{}", stderr(&dom));
    let text = visible_text(&String::from_utf8_lossy(&dom.stdout));
    let um = |x: f64| format!("{:.3} µm", x * 1e6);
    for (name, value) in [
        ("spat", f(&j["spat"]["max"])),
        ("e_uni", f(&j["e_uni"]["max_abs"])),
        ("p_size", f(&j["p_size"])),
        ("p_form", f(&j["p_form"])),
        ("l_dia", f(&j["l_dia"])),
    ] {
        assert!(text.contains(name), "{name} not on the page");
        assert!(
            text.contains(&um(value)),
            "{name} = {} not on the page",
            um(value)
        );
    }
    assert!(text.contains("sim-arm-1"), "arm id");
    assert!(text.contains("granite plate"), "conditions");
    // The calibration in use: its file, its hash, and what it says of its provenance (this
    // one was not written by `armcmm calibrate`, and the page says so).
    assert!(text.contains("Calibration in use"));
    assert!(text.contains(&cal.display().to_string()));
    assert!(text.contains("records no provenance"), "provenance");
    for fig in ["pass", "FAIL", "MPE"] {
        assert!(text.contains(fig), "{fig} on the page");
    }
    assert!(text.contains("FAIL: p_form"), "the verdict");
    assert!(text.contains("ISO 10360-12") && text.contains("ASME B89.4.22"));

    // The picture: not blank.
    let png = dir.join("report.png");
    let shot = chromium_run(
        &exe,
        &dir,
        &["--screenshot=report.png", "--window-size=1200,1600"],
        &page,
    );
    assert!(shot.status.success(), "{}", stderr(&shot));
    let st = common::python_json("png_stats.py", [&png]);
    assert_eq!(st["width"], 1200, "{st}");
    assert_eq!(st["height"], 1600, "{st}");
    // Text, tables and coloured plot marks: many colours, a fair share of ink, and ink
    // in the lower half too (the plots), not only a heading.
    assert!(f(&st["colours"]) >= 50.0, "{st}");
    assert!(f(&st["ink"]) > 0.02, "{st}");
    assert!(f(&st["ink_lower_half"]) > 0.005, "{st}");
    assert!(
        f(&st["red"]) > 0.0 && f(&st["blue"]) > 0.0,
        "verdict and plot colours: {st}"
    );
}
