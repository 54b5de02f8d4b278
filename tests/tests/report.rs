//! `vbi report`: a self-contained report.html for a run and for a sweep —
//! nothing fetched (every `src` a `data:` URI, no links out), every figure
//! there — loaded in headless Chromium without a console error and with every
//! figure decoded; and a PNG beside every SVG a sweep writes. Chromium is
//! named by `VBI_CHROMIUM` (`.ci/report.sh` installs Debian's and sets it);
//! without it the browser check says so and passes, except under `CI`.

use std::path::{Path, PathBuf};
use std::process::Command;

use vbi_tests::{bin, scenario_path, vbi_ok};

/// Every `src="…"` / `href="…"` value of the page.
fn references(html: &str) -> Vec<String> {
    let mut out = Vec::new();
    for attr in ["src=\"", "href=\""] {
        let mut rest = html;
        while let Some(i) = rest.find(attr) {
            rest = &rest[i + attr.len()..];
            let end = rest.find('"').unwrap();
            out.push(rest[..end].chars().take(40).collect());
            rest = &rest[end..];
        }
    }
    out
}

/// The report is self-contained and has exactly the expected figures.
fn check_page(path: &Path, expected: &[&str]) {
    let html = std::fs::read_to_string(path).unwrap();
    for r in references(&html) {
        assert!(
            r.starts_with("data:") || r.starts_with('#'),
            "external reference {r}"
        );
    }
    assert!(!html.contains("<link"), "no external stylesheets");
    let meta = html
        .split("name=\"vbi-figures\" content=\"")
        .nth(1)
        .and_then(|r| r.split('"').next())
        .expect("figure list");
    let figures: Vec<&str> = meta.split_whitespace().collect();
    for e in expected {
        assert!(figures.contains(e), "{e} missing from {figures:?}");
        assert!(html.contains(&format!("id=\"{e}\"")), "{e} not in the page");
    }
    assert_eq!(
        html.matches("<figure class=\"vbi-figure\"").count(),
        figures.len()
    );
    if let Some(chromium) = chromium() {
        in_chromium(&chromium, path, figures.len());
    }
}

fn chromium() -> Option<PathBuf> {
    match std::env::var_os("VBI_CHROMIUM") {
        Some(p) => Some(PathBuf::from(p)),
        None => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI must set VBI_CHROMIUM (headless Chromium; see .ci/report.sh)"
            );
            eprintln!("VBI_CHROMIUM not set: the report was not loaded in a browser here");
            None
        }
    }
}

/// Loads the page headless (fresh profile, no network features) and reads
/// what its load handler wrote on `<body>`: figures decoded, script errors;
/// the browser's console (`--enable-logging=stderr`) must be empty.
fn in_chromium(chromium: &Path, page: &Path, figures: usize) {
    // One profile per call: the tests of this binary run in parallel
    // threads of one process, and two browsers on one profile refuse to
    // start (its SingletonLock).
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let profile = tmpdir(&format!("chromium-profile-{call}"));
    std::fs::create_dir_all(&profile).unwrap();
    let url = format!("file://{}", std::fs::canonicalize(page).unwrap().display());
    let o = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=10000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--dump-dom")
        .arg(&url)
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&profile);
    let dom = String::from_utf8_lossy(&o.stdout);
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "chromium failed: {log}");
    let console: Vec<&str> = log.lines().filter(|l| l.contains("CONSOLE")).collect();
    assert!(console.is_empty(), "console messages: {console:#?}");
    let attr = |name: &str| -> String {
        let key = format!("{name}=\"");
        let body = dom.split("<body").nth(1).expect("a body");
        let head = &body[..body.find('>').unwrap()];
        head.split(&key)
            .nth(1)
            .and_then(|r| r.split('"').next())
            .unwrap_or_else(|| panic!("body has no {name}: {head}"))
            .to_owned()
    };
    assert_eq!(attr("data-errors"), "0", "script errors");
    assert_eq!(attr("data-figures"), figures.to_string());
    assert_eq!(
        attr("data-figures-rendered"),
        figures.to_string(),
        "not decoded: {}",
        attr("data-missing")
    );
}

#[test]
fn run_report_is_self_contained_and_has_every_figure() {
    let out = tmpdir("run");
    let o = out.to_str().unwrap();
    let rough = scenario_path("quickstart-rough.toml");
    vbi_ok(&[
        "run",
        rough.to_str().unwrap(),
        "--out",
        o,
        "--transport",
        "inproc",
        "--json",
    ]);
    let j: serde_json::Value = serde_json::from_str(&vbi_ok(&["report", o, "--json"])).unwrap();
    assert_eq!(j["kind"], "run");
    let page = out.join("report.html");
    assert_eq!(j["report"], page.to_str().unwrap());
    // The headline number on the page is the summary's.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let html = std::fs::read_to_string(&page).unwrap();
    let im = orchestrator::report::num(summary["impact_factor"].as_f64().unwrap());
    assert!(
        html.contains(&format!("<b>{im}</b>")),
        "IM {im} on the page"
    );
    check_page(
        &page,
        &[
            "fig-deflection",
            "fig-moment",
            "fig-contact-force",
            "fig-acceleration",
            "fig-road-profile",
            "fig-road-psd",
            "fig-iterations",
        ],
    );
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn grillage_run_report_has_the_girders() {
    let out = tmpdir("grillage");
    let o = out.to_str().unwrap();
    let s = scenario_path("t-beam-25m.toml");
    vbi_ok(&[
        "run",
        s.to_str().unwrap(),
        "--out",
        o,
        "--transport",
        "inproc",
        "--set",
        "run.free_vibration=0",
        "--set",
        "run.time_step=0.004",
        "--json",
    ]);
    vbi_ok(&["report", o]);
    let page = out.join("report.html");
    check_page(&page, &["fig-deflection", "fig-girders", "fig-iterations"]);
    std::fs::remove_dir_all(&out).unwrap();
}

/// PNG width and height from the IHDR chunk.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[1..4], b"PNG");
    let be = |k: usize| u32::from_be_bytes([bytes[k], bytes[k + 1], bytes[k + 2], bytes[k + 3]]);
    (be(16), be(20))
}

#[test]
fn sweep_report_and_a_png_beside_every_svg() {
    let out = tmpdir("sweep");
    let o = out.to_str().unwrap();
    let study = scenario_path("sweep-quickstart.toml");
    vbi_ok(&["sweep", study.to_str().unwrap(), "--out", o, "--jobs", "2"]);
    let mut svgs = 0;
    for e in std::fs::read_dir(&out).unwrap().flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "svg") {
            svgs += 1;
            let svg = std::fs::read_to_string(&p).unwrap();
            let w: f64 = svg
                .split("width=\"")
                .nth(1)
                .and_then(|r| r.split('"').next())
                .unwrap()
                .parse()
                .unwrap();
            let png = p.with_extension("png");
            let (pw, _) = png_size(
                &std::fs::read(&png).unwrap_or_else(|_| panic!("{} has no PNG", p.display())),
            );
            assert_eq!(
                f64::from(pw),
                w * f64::from(orchestrator::plot::PNG_SCALE),
                "{}",
                png.display()
            );
        }
    }
    assert!(svgs >= 4, "{svgs} figures");
    let j: serde_json::Value = serde_json::from_str(&vbi_ok(&["report", o, "--json"])).unwrap();
    assert_eq!(j["kind"], "sweep");
    let page = out.join("report.html");
    let html = std::fs::read_to_string(&page).unwrap();
    // Every cell of stats.csv is a row of the table; the code values are stated.
    let cells = std::fs::read_to_string(out.join("stats.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(cells, 4);
    assert!(html.contains("JTG D60-2015") && html.contains("AASHTO LRFD"));
    check_page(
        &page,
        &[
            "fig-im-vs-run-speed_kmh",
            "fig-im-vs-road-class",
            "fig-histogram",
            "fig-surface",
        ],
    );
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn a_directory_without_results_is_refused_by_name() {
    let d = tmpdir("empty");
    std::fs::create_dir_all(&d).unwrap();
    let o = Command::new(bin("vbi"))
        .args(["report", d.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains(d.to_str().unwrap()) && e.contains("summary.json") && e.contains("results.csv"),
        "{e}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

fn tmpdir(name: &str) -> PathBuf {
    vbi_tests::fresh_dir("report", name)
}
