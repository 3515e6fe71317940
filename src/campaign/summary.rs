//! A campaign's results: one row per run (seed, drawn values, each criterion's measured value
//! and verdict), the shard files a runner writes, their merge into one summary, and the
//! summary as CSV and JSON.
//!
//! A campaign directory holds `inputs.json` (the campaign, scenario and robot files' texts),
//! `shards/shard-K-of-N.json` (the rows of share K of N), `logs/run-NNNNNN.mcap` (the logs
//! kept) and, once merged, `summary.json`, `summary.csv` and `report.html`. The summary depends
//! on the runs alone, never on how they were split.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{Campaign, CampaignError, Drawn, Inputs, Shard};
use crate::run::{Report, Verdict, evaluate_for};
use crate::scenario::{Bound, mode_name};

/// One criterion of the scenario, as every row's results refer to it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CriterionHead {
    /// What is judged, e.g. `relative speed of object 0 33–40 s`.
    pub label: String,
    /// Unit of the measured values (SI).
    pub unit: String,
    /// The bound as text, e.g. `≤ 5 mm/s`.
    pub threshold: String,
    /// The bound's value, in `unit`.
    pub bound: f64,
    /// Whether the value must stay at most the bound (else at least).
    pub at_most: bool,
}

/// One criterion's result in one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CriterionResult {
    /// The value measured, in the criterion's unit; none if the run gave none (a deadline never
    /// met, a window without samples).
    pub measured: Option<f64>,
    /// `pass`, `fail` or `n/a`.
    pub verdict: String,
    /// Why n/a or why no value, if said.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub note: String,
}

/// A dispersed field's value in one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DrawnValue {
    /// `side:path`, e.g. `model:robot.base.mass`.
    pub field: String,
    /// Its value after the draw (SI).
    pub value: f64,
}

/// One run's results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRow {
    /// Run index (from 0).
    pub run: u64,
    /// Its seed.
    pub seed: u64,
    /// Whether no criterion failed.
    pub passed: bool,
    /// The dispersed values, in the campaign file's order.
    pub drawn: Vec<DrawnValue>,
    /// Each criterion's result, in the scenario's order.
    pub criteria: Vec<CriterionResult>,
    /// The flight software's mode at the end.
    pub final_mode: String,
    /// Events seen, by name, with counts: what a failure's cause is read from.
    pub events: BTreeMap<String, u32>,
}

/// The heads of `campaign`'s criteria: each judged on a run of the scenario's whole duration,
/// so that its label, unit and threshold are the ones every run's outcome carries.
pub fn heads(campaign: &Campaign) -> Vec<CriterionHead> {
    let d = campaign.scenario.duration;
    campaign
        .scenario
        .criteria
        .iter()
        .map(|c| {
            let o = evaluate_for(c, &[], &[], d, d, 0);
            CriterionHead {
                label: o.label,
                unit: o.unit.to_string(),
                threshold: o.threshold,
                bound: c.bound.limit(),
                at_most: matches!(c.bound, Bound::AtMost(_)),
            }
        })
        .collect()
}

/// The row of a flown run.
pub fn row_from_report(_campaign: &Campaign, drawn: &Drawn, report: &Report) -> RunRow {
    RunRow {
        run: drawn.run,
        seed: drawn.seed,
        passed: report.passed(),
        drawn: drawn
            .values
            .iter()
            .map(|(f, v)| DrawnValue {
                field: f.clone(),
                value: *v,
            })
            .collect(),
        criteria: report
            .outcomes
            .iter()
            .map(|o| CriterionResult {
                // JSON has no infinity: a value never reached is no value.
                measured: o.measured.filter(|m| m.is_finite()),
                verdict: match o.verdict {
                    Verdict::Pass => "pass",
                    Verdict::Fail => "fail",
                    Verdict::NotApplicable => "n/a",
                }
                .to_string(),
                note: if o.verdict == Verdict::Pass {
                    String::new()
                } else {
                    o.note.clone()
                },
            })
            .collect(),
        final_mode: mode_name(report.final_mode).to_string(),
        events: report
            .event_counts
            .iter()
            .map(|(k, v)| (k.clone(), *v))
            .collect(),
    }
}

/// What one shard wrote.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardFile {
    /// Which share.
    pub shard: Shard,
    /// The inputs' fingerprint ([`Inputs::fingerprint`]).
    pub fingerprint: String,
    /// Runs in the whole campaign.
    pub runs: u64,
    /// The criteria's heads.
    pub criteria: Vec<CriterionHead>,
    /// Wall time of the shard (s), for throughput; not part of the results.
    pub wall_s: f64,
    /// Parallel runs it flew.
    pub jobs: usize,
    /// Its rows, by run.
    pub rows: Vec<RunRow>,
}

/// A whole campaign's results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The campaign's name.
    pub campaign: String,
    /// Its file.
    pub campaign_file: String,
    /// The scenario's name.
    pub scenario: String,
    /// The master seed.
    pub master_seed: u64,
    /// Runs.
    pub runs: u64,
    /// Runs that passed.
    pub passed: u64,
    /// The criteria, in the scenario's order.
    pub criteria: Vec<CriterionHead>,
    /// One row per run, by run.
    pub rows: Vec<RunRow>,
}

impl Summary {
    /// The success rate's 95 % Wilson score interval (low, high).
    pub fn interval(&self) -> (f64, f64) {
        wilson(self.passed, self.runs)
    }
}

/// The 95 % Wilson score interval of a proportion of `k` successes in `n` trials (Wilson 1927):
/// unlike the normal approximation it stays within [0, 1] and is not empty at 0 or n.
pub fn wilson(k: u64, n: u64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = 1.959_963_984_540_054;
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

fn io(path: &Path, what: &str, e: impl core::fmt::Display) -> CampaignError {
    CampaignError {
        write: !(what.starts_with("read") || what == "list"),
        file: path.display().to_string(),
        field: String::new(),
        reason: format!("cannot {what}: {e}"),
    }
}

/// Writes `bytes` at `path` through a temporary file renamed into place, so a reader (a merge
/// running beside a shard) never finds half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CampaignError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| io(dir, "create the directory", e))?;
    }
    let tmp = path.with_extension(format!("tmp.{}", std::process::id()));
    let written = (|| {
        use std::io::Write as _;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        // On disk before the rename, so that a crash leaves the old file or the new one.
        f.sync_data()
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(&tmp, "write", e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(path, "rename into place", e)
    })
}

/// The most an `inputs.json` may hold: three files of at most 1 MiB each, escaped.
pub const MAX_INPUTS_BYTES: u64 = 8 << 20;

/// The most a shard file or summary may hold: a row is under 64 KiB.
pub const MAX_RESULTS_BYTES: u64 = 64 << 30;

fn read_file(path: &Path, limit: u64) -> Result<Vec<u8>, CampaignError> {
    super::read_bounded(path, limit).map_err(|r| CampaignError {
        write: false,
        file: path.display().to_string(),
        field: String::new(),
        reason: r,
    })
}

/// Checks a row against the campaign it claims to be from: its run in `shard`'s share, its
/// seed [`super::run_seed`]'s, its drawn values the ones its run draws (drawn again here), one
/// result per criterion of `heads` with a known verdict, and `passed` exactly when none failed.
/// The error says which.
pub fn check_row(
    campaign: &Campaign,
    heads: &[CriterionHead],
    shard: Shard,
    row: &RunRow,
) -> Result<(), String> {
    let run = row.run;
    if run >= campaign.runs {
        return Err(format!(
            "run {run} is not a run of the campaign (it has {} runs)",
            campaign.runs
        ));
    }
    if run % shard.n != shard.k - 1 {
        return Err(format!(
            "run {run} is not of shard {shard} (its runs are {} mod {})",
            shard.k - 1,
            shard.n
        ));
    }
    let seed = super::run_seed(campaign.seed, run);
    if row.seed != seed {
        return Err(format!(
            "run {run} has seed {}, but its seed is {seed}",
            row.seed
        ));
    }
    if row.criteria.len() != heads.len() {
        return Err(format!(
            "run {run} has {} criteria's results; the scenario has {} criteria",
            row.criteria.len(),
            heads.len()
        ));
    }
    for (i, c) in row.criteria.iter().enumerate() {
        if !matches!(c.verdict.as_str(), "pass" | "fail" | "n/a") {
            return Err(format!(
                "run {run}, criterion {i}: verdict `{}` is not pass, fail or n/a",
                c.verdict
            ));
        }
        if c.measured.is_some_and(|m| !m.is_finite()) {
            return Err(format!("run {run}, criterion {i}: its value is not finite"));
        }
    }
    let passed = row.criteria.iter().all(|c| c.verdict != "fail");
    if row.passed != passed {
        return Err(format!(
            "run {run} says passed = {}, but {} of its criteria failed",
            row.passed,
            row.criteria.iter().filter(|c| c.verdict == "fail").count()
        ));
    }
    let drawn = campaign.draw(run).map_err(|e| e.to_string())?;
    let same = drawn.values.len() == row.drawn.len()
        && drawn
            .values
            .iter()
            .zip(&row.drawn)
            .all(|((f, v), d)| *f == d.field && v.to_bits() == d.value.to_bits());
    if !same {
        return Err(format!(
            "run {run}'s drawn values are not the ones its seed draws from the campaign"
        ));
    }
    Ok(())
}

/// The shard file at `path`, if there is one.
pub fn read_shard(path: &Path) -> Result<Option<ShardFile>, CampaignError> {
    if std::fs::symlink_metadata(path).is_err() {
        return Ok(None);
    }
    let text = read_file(path, MAX_RESULTS_BYTES)?;
    serde_json::from_slice(&text)
        .map(Some)
        .map_err(|e| io(path, "read it as a shard's results", e))
}

/// Path of the inputs in a campaign directory.
pub fn inputs_path(dir: &Path) -> PathBuf {
    dir.join("inputs.json")
}

/// Path of shard `s`'s file in a campaign directory.
pub fn shard_path(dir: &Path, s: Shard) -> PathBuf {
    dir.join("shards")
        .join(format!("shard-{}-of-{}.json", s.k, s.n))
}

/// Records the campaign's inputs in `dir`; a directory that holds another campaign's is
/// refused, so that shards of two campaigns never mix.
pub fn write_inputs(dir: &Path, inputs: &Inputs) -> Result<(), CampaignError> {
    let path = inputs_path(dir);
    std::fs::create_dir_all(dir).map_err(|e| io(dir, "create the directory", e))?;
    // Held while the directory's inputs are read and written, so that two campaigns started
    // into one directory at once cannot both find it free (the OS releases it if killed).
    let lock_path = dir.join("inputs.lock");
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .map_err(|e| io(&lock_path, "create", e))?;
    lock.lock().map_err(|e| io(&lock_path, "lock", e))?;
    if std::fs::symlink_metadata(&path).is_ok()
        && let Err(e) = read_inputs(dir)
    {
        return Err(CampaignError {
            write: false,
            file: e.file,
            field: String::new(),
            reason: format!("{}; give another --out", e.reason),
        });
    }
    if let Ok(old) = read_inputs(dir)
        && old.fingerprint() != inputs.fingerprint()
    {
        return Err(CampaignError {
            write: false,
            file: path.display().to_string(),
            field: String::new(),
            reason: format!(
                "the directory holds campaign {} (other files or texts than {}): give another \
                 --out",
                old.campaign_source, inputs.campaign_source
            ),
        });
    }
    let json = serde_json::to_vec_pretty(inputs).map_err(|e| io(&path, "encode", e))?;
    write_atomic(&path, &json)
}

/// The inputs recorded in campaign directory `dir`.
pub fn read_inputs(dir: &Path) -> Result<Inputs, CampaignError> {
    let path = inputs_path(dir);
    let text = read_file(&path, MAX_INPUTS_BYTES)?;
    serde_json::from_slice(&text).map_err(|e| io(&path, "read it as a campaign's inputs", e))
}

/// Reads every shard file in `dir` and merges them into the campaign's summary, checking that
/// they are one campaign's, split one way, each share once, every run once.
pub fn merge(dir: &Path) -> Result<(Summary, Vec<ShardFile>), CampaignError> {
    let inputs = read_inputs(dir)?;
    let campaign = Campaign::from_inputs(inputs.clone())?;
    let fingerprint = inputs.fingerprint();
    let shards_dir = dir.join("shards");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&shards_dir)
        .map_err(|e| io(&shards_dir, "list", e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    names.sort();
    let bad = |p: &Path, reason: String| CampaignError {
        write: false,
        file: p.display().to_string(),
        field: String::new(),
        reason,
    };
    let mut shards: Vec<ShardFile> = Vec::new();
    for p in &names {
        let text = read_file(p, MAX_RESULTS_BYTES)?;
        let s: ShardFile =
            serde_json::from_slice(&text).map_err(|e| io(p, "read it as a shard's results", e))?;
        if s.fingerprint != fingerprint {
            return Err(bad(
                p,
                "is another campaign's shard (its inputs' fingerprint differs)".into(),
            ));
        }
        shards.push(s);
    }
    let Some(first) = shards.first() else {
        return Err(bad(&shards_dir, "holds no shard's results".into()));
    };
    let (n, runs) = (first.shard.n, first.runs);
    for (s, p) in shards.iter().zip(&names) {
        if !(1..=super::MAX_RUNS).contains(&s.runs) || s.shard.n > s.runs {
            return Err(bad(
                p,
                format!(
                    "is shard {} of a campaign of {} runs: a campaign has 1 to {} runs, split \
                     at most that many ways",
                    s.shard,
                    s.runs,
                    super::MAX_RUNS
                ),
            ));
        }
        if s.shard.n != n || s.runs != runs {
            return Err(bad(
                p,
                format!(
                    "is shard {} of {} runs; {} is shard {} of {} runs: one campaign is split \
                     one way",
                    s.shard,
                    s.runs,
                    names[0].display(),
                    first.shard,
                    first.runs
                ),
            ));
        }
    }
    let mut campaign = campaign;
    campaign.runs = runs;
    let heads = heads(&campaign);
    let mut have: Vec<u64> = Vec::with_capacity(shards.len());
    for (s, p) in shards.iter().zip(&names) {
        if *p != shard_path(dir, s.shard) {
            return Err(bad(
                p,
                format!("holds shard {}: its name is not its own", s.shard),
            ));
        }
        if s.criteria != heads {
            return Err(bad(
                p,
                "its criteria are not the scenario's (labels, units or bounds differ)".into(),
            ));
        }
        for r in &s.rows {
            check_row(&campaign, &heads, s.shard, r).map_err(|reason| bad(p, reason))?;
        }
        have.push(s.shard.k);
    }
    have.sort_unstable();
    let missing: Vec<u64> = (1..=n).filter(|k| have.binary_search(k).is_err()).collect();
    if !missing.is_empty() {
        let first: Vec<String> = missing.iter().take(5).map(|k| format!("{k}/{n}")).collect();
        let more = if missing.len() > first.len() {
            format!(" and {} more", missing.len() - first.len())
        } else {
            String::new()
        };
        return Err(bad(
            &shards_dir,
            format!(
                "{} of {n} shards have not finished: {}{more}",
                missing.len(),
                first.join(", ")
            ),
        ));
    }
    let mut rows: Vec<RunRow> = shards.iter().flat_map(|s| s.rows.iter().cloned()).collect();
    rows.sort_by_key(|r| r.run);
    for (i, r) in rows.iter().enumerate() {
        if r.run != i as u64 {
            return Err(bad(
                &shards_dir,
                format!("run {i} is missing or given twice (found run {})", r.run),
            ));
        }
    }
    if rows.len() as u64 != runs {
        return Err(bad(
            &shards_dir,
            format!("{} runs of {runs} found", rows.len()),
        ));
    }
    let summary = Summary {
        campaign: campaign.name.clone(),
        campaign_file: campaign.source().to_string(),
        scenario: campaign.scenario.name.clone(),
        master_seed: campaign.seed,
        runs,
        passed: rows.iter().filter(|r| r.passed).count() as u64,
        criteria: heads,
        rows,
    };
    Ok((summary, shards))
}

/// What a campaign directory holds of its runs' results, for a replay to compare with.
#[derive(Clone, Debug, Default)]
pub struct Recorded {
    /// Runs of the campaign as flown (`--runs`), if a shard or the summary says.
    pub runs: Option<u64>,
    /// The rows found: the summary's, else the shards' and their journals'.
    pub rows: Vec<RunRow>,
}

/// The results recorded in `dir` for `campaign` (read from its `inputs.json`): the shards'
/// files and journals must have been flown from these very inputs (an `inputs.json` edited
/// since is refused), and a summary's rows must be the campaign's ([`check_row`]).
pub fn recorded(dir: &Path, campaign: &Campaign) -> Result<Recorded, CampaignError> {
    let fingerprint = campaign.inputs.fingerprint();
    let changed = |p: &Path| CampaignError {
        write: false,
        file: inputs_path(dir).display().to_string(),
        field: String::new(),
        reason: format!(
            "is not the inputs {} was flown from (its fingerprint differs): it was changed \
             since",
            p.display()
        ),
    };
    let mut out = Recorded::default();
    let shards_dir = dir.join("shards");
    let mut names: Vec<PathBuf> = match std::fs::read_dir(&shards_dir) {
        Ok(d) => d.filter_map(|e| e.ok().map(|e| e.path())).collect(),
        Err(_) => Vec::new(),
    };
    names.sort();
    for p in &names {
        match p.extension().and_then(|x| x.to_str()) {
            Some("json") => {
                if let Some(f) = read_shard(p)? {
                    if f.fingerprint != fingerprint {
                        return Err(changed(p));
                    }
                    out.runs = Some(f.runs);
                    out.rows.extend(f.rows);
                }
            }
            Some("rows") => {
                let Some(name) = p.file_stem().and_then(|n| n.to_str()) else {
                    continue;
                };
                let Some(shard) = name
                    .strip_prefix("shard-")
                    .and_then(|r| r.split_once("-of-"))
                    .and_then(|(k, n)| Shard::parse(&format!("{k}/{n}")).ok())
                else {
                    continue;
                };
                let rows = super::journal::read(p, &fingerprint, shard).map_err(|e| {
                    if e.reason.contains("fingerprint") {
                        changed(p)
                    } else {
                        e
                    }
                })?;
                out.rows.extend(rows.unwrap_or_default());
            }
            _ => {}
        }
    }
    if std::fs::symlink_metadata(dir.join("summary.json")).is_ok() {
        let s = read_summary(dir)?;
        let mut c = campaign.clone();
        c.runs = s.runs;
        let heads = heads(&c);
        for r in &s.rows {
            check_row(&c, &heads, Shard::ALL, r).map_err(|reason| CampaignError {
                write: false,
                file: dir.join("summary.json").display().to_string(),
                field: String::new(),
                reason: format!("is not this campaign's: {reason}"),
            })?;
        }
        out.runs = Some(s.runs);
        out.rows = s.rows;
    }
    Ok(out)
}

/// A CSV field, quoted if it must be.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The summary as CSV: one row per run, the drawn values and each criterion's measured value
/// and verdict as columns (values in SI, `{:?}` so that they read back exactly).
pub fn csv(s: &Summary) -> String {
    let mut out = String::new();
    let mut head = vec!["run".to_string(), "seed".into(), "passed".into()];
    if let Some(r) = s.rows.first() {
        head.extend(r.drawn.iter().map(|d| d.field.clone()));
    }
    for c in &s.criteria {
        let unit = if c.unit.is_empty() {
            String::new()
        } else {
            format!(" [{}]", c.unit)
        };
        head.push(format!("{}{unit}", c.label));
        head.push(format!("{} verdict", c.label));
    }
    head.push("final mode".into());
    out.push_str(
        &head
            .iter()
            .map(|h| csv_field(h))
            .collect::<Vec<_>>()
            .join(","),
    );
    out.push('\n');
    for r in &s.rows {
        let mut f = vec![r.run.to_string(), r.seed.to_string(), r.passed.to_string()];
        f.extend(r.drawn.iter().map(|d| format!("{:?}", d.value)));
        for c in &r.criteria {
            f.push(c.measured.map_or_else(String::new, |m| format!("{m:?}")));
            f.push(c.verdict.clone());
        }
        f.push(r.final_mode.clone());
        out.push_str(&f.iter().map(|x| csv_field(x)).collect::<Vec<_>>().join(","));
        out.push('\n');
    }
    out
}

/// Writes `summary.json`, `summary.csv` and `report.html` into `dir`.
pub fn write_summary(dir: &Path, s: &Summary, throughput: &str) -> Result<(), CampaignError> {
    let json_path = dir.join("summary.json");
    let json = serde_json::to_vec_pretty(s).map_err(|e| io(&json_path, "encode", e))?;
    write_atomic(&json_path, &json)?;
    write_atomic(&dir.join("summary.csv"), csv(s).as_bytes())?;
    let html = super::report::html(s, dir, throughput);
    write_atomic(&dir.join("report.html"), html.as_bytes())
}

/// Reads `summary.json` of `dir`.
pub fn read_summary(dir: &Path) -> Result<Summary, CampaignError> {
    let path = dir.join("summary.json");
    let text = read_file(&path, MAX_RESULTS_BYTES)?;
    serde_json::from_slice(&text).map_err(|e| io(&path, "read it as a campaign summary", e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_published_values() {
        // Newcombe (1998), Table I: 81/263 → 0.2553–0.3662; 15/148 → 0.0624–0.1605;
        // 0/20 → 0–0.1611.
        let close = |a: f64, b: f64| (a - b).abs() < 5e-5;
        let (l, h) = wilson(81, 263);
        assert!(close(l, 0.2553) && close(h, 0.3662), "{l} {h}");
        let (l, h) = wilson(15, 148);
        assert!(close(l, 0.0624) && close(h, 0.1605), "{l} {h}");
        let (l, h) = wilson(0, 20);
        assert!(l == 0.0 && close(h, 0.1611), "{l} {h}");
    }

    #[test]
    fn csv_quotes_what_it_must() {
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(csv_field("plain"), "plain");
    }
}
