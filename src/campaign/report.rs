//! A campaign's report: one self-contained HTML page (inline SVG, no script) with the success
//! rate and its 95 % Wilson interval, a histogram of each criterion's measured values against
//! its bound, and the worst runs with the command that replays each.

use std::fmt::Write as _;
use std::path::Path;

use super::summary::{CriterionHead, RunRow, Summary};
use crate::run::display;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// How far a run's value goes toward (≥ 1: past) its bound: value/bound for an upper bound,
/// bound/value for a lower one; a value that fails without a figure counts as infinitely far.
pub fn severity(head: &CriterionHead, measured: Option<f64>, failed: bool) -> f64 {
    match measured {
        None if failed => f64::INFINITY,
        None => 0.0,
        Some(v) if head.at_most => {
            if head.bound > 0.0 {
                v / head.bound
            } else if v > 0.0 {
                f64::INFINITY
            } else {
                0.0
            }
        }
        Some(v) => {
            if v > 0.0 {
                head.bound / v
            } else if head.bound > 0.0 {
                f64::INFINITY
            } else {
                0.0
            }
        }
    }
}

/// Runs from worst to best: most criteria failed first, then the largest [`severity`].
pub fn worst(s: &Summary) -> Vec<(&RunRow, usize, f64)> {
    let mut ranked: Vec<(&RunRow, usize, f64)> = s
        .rows
        .iter()
        .map(|r| {
            let failed = r.criteria.iter().filter(|c| c.verdict == "fail").count();
            let sev = r
                .criteria
                .iter()
                .zip(&s.criteria)
                .map(|(c, h)| severity(h, c.measured, c.verdict == "fail"))
                .fold(0.0, f64::max);
            (r, failed, sev)
        })
        .collect();
    ranked.sort_by(|a, b| {
        b.1.cmp(&a.1)
            .then(b.2.total_cmp(&a.2))
            .then(a.0.run.cmp(&b.0.run))
    });
    ranked
}

/// One criterion's histogram as an SVG element.
fn histogram(head: &CriterionHead, values: &[(f64, bool)]) -> String {
    const W: f64 = 560.0;
    const H: f64 = 170.0;
    const L: f64 = 50.0;
    const B: f64 = 30.0;
    const BINS: usize = 24;
    let mut svg = String::new();
    let _ = write!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="11">"#
    );
    if values.is_empty() {
        let _ = write!(
            svg,
            r#"<text x="{L}" y="{}">no run gave a value</text></svg>"#,
            H / 2.0
        );
        return svg;
    }
    let lo = values.iter().map(|v| v.0).fold(head.bound, f64::min);
    let hi = values.iter().map(|v| v.0).fold(head.bound, f64::max);
    let (lo, hi) = if hi - lo > 1e-12 * hi.abs().max(1.0) {
        let pad = 0.04 * (hi - lo);
        (lo - pad, hi + pad)
    } else {
        (lo - 0.5 * lo.abs().max(1e-3), hi + 0.5 * hi.abs().max(1e-3))
    };
    let mut pass = [0usize; BINS];
    let mut fail = [0usize; BINS];
    for &(v, ok) in values {
        let i = (((v - lo) / (hi - lo)) * BINS as f64).floor() as usize;
        let i = i.min(BINS - 1);
        if ok {
            pass[i] += 1;
        } else {
            fail[i] += 1;
        }
    }
    let top = (0..BINS)
        .map(|i| pass[i] + fail[i])
        .max()
        .unwrap_or(1)
        .max(1) as f64;
    let plot_w = W - L - 10.0;
    let plot_h = H - B - 10.0;
    let x = |v: f64| L + (v - lo) / (hi - lo) * plot_w;
    let bw = plot_w / BINS as f64;
    for i in 0..BINS {
        let x0 = L + i as f64 * bw;
        let hp = pass[i] as f64 / top * plot_h;
        let hf = fail[i] as f64 / top * plot_h;
        let base = 10.0 + plot_h;
        if pass[i] > 0 {
            let _ = write!(
                svg,
                "<rect x=\"{x0:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{hp:.1}\" fill=\"#4a9\"><title>{} pass</title></rect>",
                base - hp,
                bw - 1.0,
                pass[i]
            );
        }
        if fail[i] > 0 {
            let _ = write!(
                svg,
                "<rect x=\"{x0:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{hf:.1}\" fill=\"#d54\"><title>{} fail</title></rect>",
                base - hp - hf,
                bw - 1.0,
                fail[i]
            );
        }
    }
    let base = 10.0 + plot_h;
    let _ = write!(
        svg,
        "<line x1=\"{L}\" y1=\"{base}\" x2=\"{}\" y2=\"{base}\" stroke=\"#333\"/>",
        W - 10.0
    );
    let _ = write!(
        svg,
        "<text x=\"{}\" y=\"18\" text-anchor=\"end\">{}</text><text x=\"{}\" y=\"{base}\" text-anchor=\"end\">0</text>",
        L - 4.0,
        top as usize,
        L - 4.0
    );
    for v in [lo, 0.5 * (lo + hi), hi] {
        let _ = write!(
            svg,
            "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            x(v).clamp(L + 20.0, W - 40.0),
            base + 14.0,
            esc(&display(Some(v), &head.unit))
        );
    }
    let bx = x(head.bound);
    let _ = write!(
        svg,
        "<line x1=\"{bx:.1}\" y1=\"6\" x2=\"{bx:.1}\" y2=\"{base}\" stroke=\"#000\" stroke-dasharray=\"4 3\"/><text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\" font-weight=\"bold\">bound {}</text>",
        bx.clamp(L + 30.0, W - 50.0),
        base + 27.0,
        esc(&head.threshold)
    );
    svg.push_str("</svg>");
    svg
}

/// The report page for `s`, whose directory is `dir` (for the replay commands); `throughput`
/// is a line on how long it took.
pub fn html(s: &Summary, dir: &Path, throughput: &str) -> String {
    let (lo, hi) = s.interval();
    let rate = if s.runs > 0 {
        s.passed as f64 / s.runs as f64
    } else {
        0.0
    };
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{name}: campaign report</title>\
<style>body{{font-family:sans-serif;max-width:980px;margin:2em auto;color:#222}}\
table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:3px 7px;font-size:13px}}\
th{{background:#f3f3f3}}code{{background:#f5f5f5;padding:1px 4px}}.big{{font-size:28px;font-weight:bold}}\
.fail{{color:#c33}}.pass{{color:#284}}</style></head><body>\n",
        name = esc(&s.campaign)
    );
    let _ = writeln!(
        h,
        "<h1>Campaign {}</h1><p>scenario <b>{}</b>, {} runs, master seed {}, file <code>{}</code></p>",
        esc(&s.campaign),
        esc(&s.scenario),
        s.runs,
        s.master_seed,
        esc(&s.campaign_file)
    );
    let _ = writeln!(
        h,
        "<p class=\"big\">{:.1} % success</p><p>{} of {} runs passed every criterion; 95 % \
         interval {:.1} % to {:.1} % (Wilson score interval).</p><p>{}</p>",
        rate * 100.0,
        s.passed,
        s.runs,
        lo * 100.0,
        hi * 100.0,
        esc(throughput)
    );
    h.push_str("<h2>Criteria</h2>\n<table><tr><th>criterion</th><th>bound</th><th>pass</th><th>fail</th><th>n/a</th><th>worst</th></tr>\n");
    for (i, c) in s.criteria.iter().enumerate() {
        let count = |v: &str| s.rows.iter().filter(|r| r.criteria[i].verdict == v).count();
        let worst = s
            .rows
            .iter()
            .filter_map(|r| r.criteria[i].measured)
            .reduce(|a, b| if c.at_most { a.max(b) } else { a.min(b) });
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td class=\"pass\">{}</td><td class=\"fail\">{}</td><td>{}</td><td>{}</td></tr>",
            esc(&c.label),
            esc(&c.threshold),
            count("pass"),
            count("fail"),
            count("n/a"),
            esc(&display(worst, &c.unit))
        );
    }
    h.push_str("</table>\n");
    for (i, c) in s.criteria.iter().enumerate() {
        let values: Vec<(f64, bool)> = s
            .rows
            .iter()
            .filter_map(|r| {
                let x = &r.criteria[i];
                x.measured.map(|m| (m, x.verdict != "fail"))
            })
            .collect();
        let missing = s.rows.len() - values.len();
        let _ = write!(h, "<h3>{}</h3>", esc(&c.label));
        h.push_str(&histogram(c, &values));
        if missing > 0 {
            let _ = write!(
                h,
                "<p>{missing} runs gave no value (a deadline never met, or n/a).</p>"
            );
        }
        h.push('\n');
    }
    h.push_str("<h2>Worst runs</h2>\n<table><tr><th>run</th><th>seed</th><th>verdict</th><th>criteria failed</th><th>final mode</th><th>replay</th></tr>\n");
    for (r, failed, _) in worst(s).into_iter().take(10) {
        let names: Vec<String> = r
            .criteria
            .iter()
            .zip(&s.criteria)
            .filter(|(x, _)| x.verdict == "fail")
            .map(|(x, hd)| format!("{} ({})", hd.label, display(x.measured, &hd.unit)))
            .collect();
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td class=\"{}\">{}</td><td>{}</td><td>{}</td><td><code>fsw-sim campaign replay {} {}</code></td></tr>",
            r.run,
            r.seed,
            if r.passed { "pass" } else { "fail" },
            if r.passed { "pass" } else { "FAIL" },
            esc(&if failed == 0 {
                "-".to_string()
            } else {
                names.join("; ")
            }),
            esc(&r.final_mode),
            esc(&dir.display().to_string()),
            r.run
        );
    }
    h.push_str("</table>\n");
    if let Some(r) = s.rows.first()
        && !r.drawn.is_empty()
    {
        h.push_str("<h2>Dispersed fields</h2>\n<table><tr><th>field</th><th>min</th><th>mean</th><th>max</th></tr>\n");
        for (k, d) in r.drawn.iter().enumerate() {
            let xs: Vec<f64> = s
                .rows
                .iter()
                .filter_map(|r| r.drawn.get(k))
                .map(|d| d.value)
                .collect();
            let mean = xs.iter().sum::<f64>() / xs.len() as f64;
            let min = xs.iter().copied().fold(f64::INFINITY, f64::min);
            let max = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let _ = writeln!(
                h,
                "<tr><td><code>{}</code></td><td>{min:.6}</td><td>{mean:.6}</td><td>{max:.6}</td></tr>",
                esc(&d.field)
            );
        }
        h.push_str("</table>\n<p>Values in SI units; `model:` fields are what the flight software believes, `plant:` fields what the simulated robot is.</p>\n");
    }
    h.push_str("</body></html>\n");
    h
}
