//! `fsw-sim`: fly a scenario with the flight software in the loop with the simulated robot, judge
//! it by the scenario's pass/fail criteria, and log the run for Foxglove; `fsw-sim recover`
//! makes a log cut short by a kill complete and indexed.
//!
//! Exit status: 0 no criterion failed; 1 a criterion failed; 2 bad arguments, scenario or robot
//! file; 3 the log could not be written (whatever the criteria); 4 the flight computer could not
//! be started or its link failed (its watchdog included); 5 the run cannot be trusted (the two
//! sides' digests or tick counts differ, messages were dropped on the link, or commands the
//! ground never sent ran on board); 128 + the signal's number after SIGINT (130), SIGTERM (143) or
//! SIGHUP (129), the log finished cleanly.

mod flight;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use clap::{Parser, Subcommand};
use freeflyer::inputs::{Inputs, Loaded};
use freeflyer::logging::RunLog;
use freeflyer::run::{Report, RunOptions, Verdict, display};
use freeflyer::scenario::{BUILTIN, DEFAULT_SCENARIO, ScenarioFile, mode_name};
use fsw::time::WallClock;
use plant::PlantConfig;

/// `println!` that ignores a closed stdout (`fsw-sim | head`): the run and its log go on.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

const EXIT_FAILED: u8 = 1;
const EXIT_BAD_INPUT: u8 = 2;
const EXIT_LOG: u8 = 3;
/// A signal's exit status is this plus its number, as a shell reports a process it killed.
const EXIT_SIGNAL_BASE: u8 = 128;
const EXIT_LINK: u8 = 4;
/// The run cannot be trusted: the two sides disagree, messages were dropped on the link, or the
/// flight software ran commands the ground never sent (the summary's INTEGRITY lines).
const EXIT_INTEGRITY: u8 = 5;
/// Where `--live` alone serves: loopback only, Foxglove's usual port.
const DEFAULT_LIVE: &str = "127.0.0.1:8765";

/// Fly a scenario: flight software and simulated robot in lockstep at 1 kHz.
///
/// The run is judged by the scenario's pass/fail criteria (printed at the end) and logged as an
/// MCAP file to open in Foxglove (import assets/foxglove/layout.json for the ready layout).
/// The shipped scenarios are built into the binary; --scenario also takes a path to a file.
/// The log is written beside its path as <name>.<pid>-<n>.partial and renamed into place when
/// finished; `fsw-sim recover` completes one left by a kill.
///
/// Exit status: 0 no criterion failed, 1 a criterion failed, 2 bad arguments or files,
/// 3 log write error (whatever the criteria), 4 the flight computer could not be started or its
/// link failed (no valid answer within the watchdog's 0.5 s included), 5 the run cannot be
/// trusted (digests or tick counts differ, messages dropped on the link, commands run on board
/// that the ground never sent), 128 + the signal after SIGINT (130), SIGTERM (143) or SIGHUP (129); the log is
/// then finished cleanly.
#[derive(Parser, Debug)]
#[command(
    name = "fsw-sim",
    version,
    about,
    long_about,
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Tool>,

    #[command(flatten)]
    fly: Args,
}

#[derive(Subcommand, Debug)]
enum Tool {
    /// Rewrite a log cut short (killed, or a power loss: no summary or footer) into a complete,
    /// indexed MCAP file with everything up to its last whole chunk.
    Recover {
        /// The log to recover, e.g. station-keep.mcap.4711-0.partial.
        file: PathBuf,
        /// Where to write it (default: <name>.recovered.mcap beside it).
        #[arg(long, short, value_name = "PATH")]
        out: Option<PathBuf>,
    },
    /// Fly a Monte Carlo campaign (a scenario many times, each run with its own seed and
    /// dispersed plant and model), or one share of it (--shard), and sum it up in DIR:
    /// summary.csv, summary.json and report.html. `campaign merge DIR` sums up the shards of a
    /// split campaign; `campaign replay DIR RUN` flies one run again, with its log.
    Campaign(CampaignCmd),
    /// Write the flight software's dictionaries for a ground system, generated from its tables:
    /// an XTCE 1.2 mission database (Yamcs loads it; ground/yamcs ships a copy), Yamcs's event
    /// templates, or OpenC3 COSMOS command and telemetry definitions.
    Dictionary {
        /// What to write: xtce, yamcs-events (PusEventDecoder's templates) or cosmos.
        #[arg(long, value_name = "FORMAT", default_value = "xtce", value_parser = ["xtce", "yamcs-events", "cosmos"])]
        format: String,
        /// Where to write it (default: standard output).
        #[arg(long, short, value_name = "PATH")]
        out: Option<PathBuf>,
    },
}

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
struct CampaignCmd {
    #[command(subcommand)]
    tool: Option<CampaignTool>,

    #[command(flatten)]
    run: CampaignArgs,
}

#[derive(clap::Args, Debug)]
struct CampaignArgs {
    /// The campaign file (assets/campaigns/*.toml).
    #[arg(value_name = "FILE", required = true)]
    file: Option<PathBuf>,

    /// The campaign's directory: inputs, shard results, logs, summary and report.
    #[arg(long, short, value_name = "DIR", required = true)]
    out: Option<PathBuf>,

    /// Runs flown at once (default: every core).
    #[arg(long, short, value_name = "N")]
    jobs: Option<usize>,

    /// Fly the first N runs instead of the file's number (the runs and their seeds are the
    /// same whatever N).
    #[arg(long, value_name = "N")]
    runs: Option<u64>,

    /// Fly share K of N (every N-th run from run K-1) and write only its results; `campaign
    /// merge DIR` sums up the shards once all have finished.
    #[arg(long, value_name = "K/N", value_parser = freeflyer::campaign::Shard::parse)]
    shard: Option<freeflyer::campaign::Shard>,

    /// Which runs keep their MCAP log in DIR/logs: all, failed (flown again with the log) or
    /// none.
    #[arg(long, value_name = "WHICH", default_value = "failed", value_parser = ["all", "failed", "none"])]
    logs: String,

    /// Keep the runs an interrupted flight into DIR finished (signalled, killed, out of disk)
    /// and fly only the others; the summary is the one an uninterrupted campaign writes.
    #[arg(long)]
    resume: bool,
}

#[derive(Subcommand, Debug)]
enum CampaignTool {
    /// Sum up a campaign's shards (DIR/shards) into DIR/summary.{csv,json} and report.html.
    Merge {
        /// The campaign's directory.
        dir: PathBuf,
    },
    /// Fly run RUN of the campaign in DIR again, alone, with its log, and check that it gives
    /// the campaign's results for it.
    Replay {
        /// The campaign's directory.
        dir: PathBuf,
        /// The run (from 0, as in the summary).
        run: u64,
        /// Where to write the log (default: DIR/logs/replay-NNNNNN.mcap).
        #[arg(long, short, value_name = "PATH")]
        out: Option<PathBuf>,
    },
}

#[derive(clap::Args, Debug)]
struct Args {
    /// Scenario to fly: a shipped name (see --list) or a path to a scenario .toml file.
    #[arg(long, short, value_name = "NAME|PATH", default_value = DEFAULT_SCENARIO)]
    scenario: String,

    /// Simulated run length in seconds, at most 3600 (default: the scenario's own). Criteria
    /// whose window starts after the end are reported n/a.
    #[arg(long, short, value_name = "S", allow_negative_numbers = true)]
    duration: Option<f64>,

    /// Seed of the plant's sensor noise; the same seed gives the same run and the same log.
    #[arg(long, value_name = "N", default_value_t = PlantConfig::default().seed)]
    seed: u64,

    /// MCAP log file to write (default: <scenario>.mcap in the working directory). It replaces
    /// an MCAP file there, never an input of the run or a file of another kind.
    #[arg(long, short, value_name = "PATH")]
    out: Option<PathBuf>,

    /// Pace the run by the wall clock (1 simulated second per second) instead of lockstep as
    /// fast as it goes. The log then drops records rather than hold up the loop.
    #[arg(long)]
    realtime: bool,

    /// Do not write a log.
    #[arg(long)]
    no_log: bool,

    /// Serve the run live to Foxglove (Open connection → Foxglove WebSocket) on ADDR, default
    /// 127.0.0.1:8765: the log's channels, message for message as they are written (port 0:
    /// one the OS picks; the address is printed on stderr). Usually with --realtime.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = DEFAULT_LIVE
    )]
    live: Option<String>,

    /// List the shipped scenarios and exit.
    #[arg(long)]
    list: bool,

    /// Robot description to use instead of the built-in assets/robot.toml.
    #[arg(long, value_name = "PATH")]
    robot: Option<PathBuf>,

    /// Where the flight software runs: in this process, in an fsw-node process over a socket,
    /// or on the emulated Cortex-M7 under QEMU.
    #[arg(long, value_enum, default_value = "inproc")]
    fsw: flight::Where,

    /// The socket to the flight computer process (--fsw process).
    #[arg(long, value_enum, default_value = "udp")]
    link: flight::Link,

    /// Fly against a flight computer already listening at ADDR (udp:HOST:PORT or unix:PATH),
    /// e.g. one started with `fsw-node --listen udp:127.0.0.1:4000`.
    #[arg(long, value_name = "ADDR")]
    connect: Option<String>,

    /// The link key for --connect: the file the flight computer was started with (64
    /// hexadecimal digits, mode 600).
    #[arg(long, value_name = "FILE")]
    key_file: Option<PathBuf>,

    /// The fsw-node executable for --fsw process (default: beside fsw-sim).
    #[arg(long, value_name = "PATH")]
    node: Option<PathBuf>,

    /// The firmware image for --fsw qemu (default: bins/fsw-firmware, built if needed).
    #[arg(long, value_name = "PATH")]
    firmware: Option<PathBuf>,

    /// Open the radio to a ground system outside this process, e.g. Yamcs (ground/yamcs):
    /// udp (telemetry datagrams to 127.0.0.1:10015, telecommands received on 127.0.0.1:10025),
    /// udp:TM_ADDR,TC_ADDR, or tcp[:TM_ADDR,TC_ADDR] (served there, packets back to back).
    /// Bare packets, unauthenticated: `udp-insecure` and `tcp-insecure` are the same endpoints.
    /// Its telecommands go through the scenario's link like the timeline's; it gets every
    /// telemetry packet the ground receives. Usually with --realtime.
    #[arg(long, value_name = "ENDPOINT", num_args = 0..=1, default_missing_value = "udp")]
    ground: Option<String>,

    /// Allow --ground addresses that are not loopback.
    #[arg(long, requires = "ground")]
    ground_remote: bool,

    /// Write every telemetry packet the ground received to DIR/tm.bin and every telecommand it
    /// sent to DIR/tc.bin, back to back (a file to replay into a ground system).
    #[arg(long, value_name = "DIR")]
    packets: Option<PathBuf>,

    /// The SDLS key of a scenario that flies frames (`ground_link.space_link = "frames"`): a
    /// file of 64 hex digits (AES-256), or the key's 32 octets (Yamcs's keyFile), mode 0600. The flight computer this run starts is given
    /// it too (one started by hand takes its own `fsw-node --sdls-key-file`). Without it the
    /// built-in test key is used, which is public.
    #[arg(long, value_name = "FILE")]
    sdls_key_file: Option<PathBuf>,

    /// What the radio carries, instead of the scenario's `ground_link.space_link`: bare space
    /// packets, or TC and TM transfer frames with COP-1 and SDLS. With --ground, `frames` hands
    /// the secured link to the outside ground system (Yamcs's frame links, ground/yamcs's
    /// `frames` profile): its TC frames go up as they are, every TM frame goes out to it; give
    /// --timeline off, as its COP-1 alone flies the uplink.
    #[arg(long, value_name = "packets|frames", value_parser = ["packets", "frames"])]
    space_link: Option<String>,

    /// Fly the scenario's command timeline (on, the default) or not (off: commands come only
    /// from --ground).
    #[arg(long, value_name = "on|off", default_value = "on", value_parser = ["on", "off"])]
    timeline: String,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    ignore_file_size_signal();
    let result = match &cli.command {
        Some(Tool::Recover { file, out }) => recover(file, out.as_deref()),
        Some(Tool::Campaign(c)) => campaign(c),
        Some(Tool::Dictionary { format, out }) => dictionary(format, out.as_deref()),
        None if cli.fly.list => {
            list();
            Ok(0)
        }
        None => fly(&cli.fly),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err((code, msg)) => {
            eprintln!("fsw-sim: {msg}");
            ExitCode::from(code)
        }
    }
}

/// `fsw-sim dictionary [--format F] [-o PATH]`.
fn dictionary(format: &str, out: Option<&Path>) -> Result<u8, (u8, String)> {
    use freeflyer::dictionary;
    let text = match format {
        "cosmos" => dictionary::cosmos(),
        "yamcs-events" => dictionary::yamcs_events(),
        _ => dictionary::xtce(),
    };
    match out {
        Some(path) => std::fs::write(path, text).map_err(|e| {
            (
                EXIT_LOG,
                format!("-o {}: cannot write: {e}", path.display()),
            )
        })?,
        None => {
            use std::io::Write as _;
            let _ = std::io::stdout().write_all(text.as_bytes());
        }
    }
    Ok(0)
}

/// `fsw-sim recover FILE [-o OUT]`.
fn recover(file: &Path, out: Option<&Path>) -> Result<u8, (u8, String)> {
    let out = match out {
        Some(o) => o.to_path_buf(),
        None => {
            let base = tools::partial_target(file).unwrap_or_else(|| file.to_path_buf());
            let name = base
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "log".into());
            let stem = name.strip_suffix(".mcap").unwrap_or(&name);
            base.with_file_name(format!("{stem}.recovered.mcap"))
        }
    };
    if !same_file(&out, file) {
        check_replaceable(&out)
            .map_err(|m| (EXIT_BAD_INPUT, format!("-o {}: {m}", out.display())))?;
    }
    match tools::recover(file, &out) {
        Ok(kept) => {
            out!(
                "recovered {} messages, {} attachments and {} metadata records ({} channels) into {}",
                kept.messages,
                kept.attachments,
                kept.metadata,
                kept.channels,
                out.display()
            );
            if let Some(cut) = &kept.cut {
                out!("  {} ended early: {cut}", file.display());
            }
            if kept.orphans > 0 {
                out!("  {} messages of undeclared channels dropped", kept.orphans);
            }
            if kept.damaged_chunks + kept.damaged_records > 0 {
                out!(
                    "  {} damaged chunks and {} damaged records skipped (first: {})",
                    kept.damaged_chunks,
                    kept.damaged_records,
                    kept.damage.as_deref().unwrap_or("?")
                );
            }
            Ok(0)
        }
        Err(e @ tools::RecoverError::Write { .. }) => Err((EXIT_LOG, e.to_string())),
        Err(e) => Err((EXIT_BAD_INPUT, e.to_string())),
    }
}

/// `fsw-sim campaign ...`: exit 0 once the campaign has flown and been summed up, whatever
/// its success rate (a shard must end well for the merge queued after it); 2 for bad input;
/// 3 when results or logs could not be written.
fn campaign(c: &CampaignCmd) -> Result<u8, (u8, String)> {
    use freeflyer::campaign::{self, Campaign, KeepLogs, Shard, summary};
    let bad = |e: campaign::CampaignError| {
        let code = if e.write { EXIT_LOG } else { EXIT_BAD_INPUT };
        (code, e.to_string())
    };
    match &c.tool {
        Some(CampaignTool::Merge { dir }) => {
            let (s, shards) = summary::merge(dir).map_err(bad)?;
            let wall: f64 = shards.iter().map(|s| s.wall_s).sum();
            let line = format!(
                "{} shards, {:.1} s of wall time in all ({:.2} s per run)",
                shards.len(),
                wall,
                wall / s.runs.max(1) as f64
            );
            summary::write_summary(dir, &s, &line).map_err(|e| (EXIT_LOG, e.to_string()))?;
            print_campaign(&s, dir);
            Ok(0)
        }
        Some(CampaignTool::Replay { dir, run, out }) => {
            let inputs = summary::read_inputs(dir).map_err(bad)?;
            let mut camp = Campaign::from_inputs(inputs).map_err(bad)?;
            // The campaign's own row for this run (its summary's, or a shard's), and the
            // shards' word on the inputs they were flown from.
            let results = summary::recorded(dir, &camp).map_err(bad)?;
            if let Some(runs) = results.runs {
                camp.runs = runs;
            }
            if *run >= camp.runs {
                return Err((
                    EXIT_BAD_INPUT,
                    format!(
                        "run {run}: campaign {} in {} has runs 0 to {}",
                        camp.name,
                        dir.display(),
                        camp.runs - 1
                    ),
                ));
            }
            let drawn = camp.draw(*run).map_err(bad)?;
            let path = out
                .clone()
                .unwrap_or_else(|| dir.join("logs").join(format!("replay-{run:06}.mcap")));
            check_replaceable(&path)
                .map_err(|m| (EXIT_BAD_INPUT, format!("{}: {m}", path.display())))?;
            out!(
                "replaying run {run} of {} (seed {}):",
                camp.name,
                drawn.seed
            );
            for (f, v) in &drawn.values {
                out!("  {f} = {v}");
            }
            let row = campaign::fly(&camp, &drawn, Some(&path)).map_err(bad)?;
            let heads = summary::heads(&camp);
            for (h, r) in heads.iter().zip(&row.criteria) {
                out!(
                    "  {:<52} {:>16} {:>22}  {}",
                    h.label,
                    display(r.measured, &h.unit),
                    h.threshold,
                    r.verdict
                );
            }
            out!("log: {}", path.display());
            let recorded = results.rows.into_iter().find(|r| r.run == *run);
            match recorded {
                Some(r) if r == row => out!("same results as the campaign's run {run}"),
                Some(_) => {
                    return Err((
                        EXIT_FAILED,
                        format!("run {run} replayed gives other results than the campaign's"),
                    ));
                }
                None => out!(
                    "(run {run} has not flown in {}: no results to compare with)",
                    dir.display()
                ),
            }
            Ok(if row.passed { 0 } else { EXIT_FAILED })
        }
        None => {
            let a = &c.run;
            let (Some(file), Some(dir)) = (&a.file, &a.out) else {
                return Err((EXIT_BAD_INPUT, "campaign FILE --out DIR".into()));
            };
            let mut camp = Campaign::from_file(file).map_err(bad)?;
            if let Some(n) = a.runs {
                if !(1..=campaign::MAX_RUNS).contains(&n) {
                    return Err((
                        EXIT_BAD_INPUT,
                        format!("--runs {n}: must be 1 to {}", campaign::MAX_RUNS),
                    ));
                }
                camp.runs = n;
            }
            let logs = match a.logs.as_str() {
                "all" => KeepLogs::All,
                "none" => KeepLogs::None,
                _ => KeepLogs::Failed,
            };
            let jobs = a
                .jobs
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            let shard = a.shard.unwrap_or(Shard::ALL);
            let total = camp.shard_runs(shard).count();
            out!(
                "campaign {} ({}): {} runs of {}{}, {jobs} at a time, into {}",
                camp.name,
                camp.source(),
                total,
                camp.scenario.name,
                if a.shard.is_some() {
                    format!(" (shard {shard} of {} runs)", camp.runs)
                } else {
                    String::new()
                },
                dir.display()
            );
            let started = Instant::now();
            let bar = std::io::stdout().is_terminal().then(|| {
                let b = indicatif::ProgressBar::with_draw_target(
                    Some(total as u64),
                    indicatif::ProgressDrawTarget::stdout(),
                );
                if let Ok(style) = indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] {pos}/{len} runs  {msg}  (eta {eta})",
                ) {
                    b.set_style(style.progress_chars("=> "));
                }
                b
            });
            if shard.n > camp.runs {
                return Err((
                    EXIT_BAD_INPUT,
                    format!(
                        "--shard {shard}: a campaign of {} runs is split into at most {} shards",
                        camp.runs, camp.runs
                    ),
                ));
            }
            let signal = install_stop_signals();
            let opts = campaign::ShardOptions {
                jobs,
                logs,
                resume: a.resume,
                stop: &signal,
            };
            // Runs a resumed shard found done: the time left is estimated from the runs flown
            // now, not from those.
            let resumed = std::sync::OnceLock::<usize>::new();
            let end = campaign::run_shard_with(&camp, dir, shard, &opts, |p| {
                let msg = format!("{} failed", p.failed);
                let before = *resumed.get_or_init(|| {
                    let before = p.done.saturating_sub(1);
                    if let Some(b) = &bar {
                        b.set_position(before as u64);
                        b.reset_eta();
                    }
                    before
                });
                match &bar {
                    Some(b) => {
                        b.set_position(p.done as u64);
                        b.set_message(msg);
                    }
                    None => {
                        let t = started.elapsed().as_secs_f64();
                        let flown = p.done.saturating_sub(before).max(1);
                        let left = t / flown as f64 * (p.total - p.done) as f64;
                        out!(
                            "  run {:>5} {}  ({}/{} done, {msg}, {t:.0} s, about {left:.0} s left)",
                            p.row.run,
                            if p.row.passed { "pass" } else { "FAIL" },
                            p.done,
                            p.total
                        );
                    }
                }
            })
            .map_err(bad);
            if let Some(b) = &bar {
                b.finish_and_clear();
            }
            let shard_file = match end? {
                campaign::ShardEnd::Finished(f) => f,
                campaign::ShardEnd::Stopped { done, total } => {
                    let sig = signal.load(Ordering::SeqCst);
                    out!(
                        "stopped by signal {sig}: {done} of {total} runs finished and kept in {}; \
                         to fly the others, give the same command with --resume",
                        campaign::journal::journal_path(dir, shard).display(),
                    );
                    return Ok(EXIT_SIGNAL_BASE.saturating_add(sig.min(127) as u8));
                }
            };
            let wall = started.elapsed().as_secs_f64();
            let rows = shard_file.rows.len();
            let kept = resumed.get().copied().unwrap_or(0).min(rows);
            let line = if kept > 0 {
                format!(
                    "{rows} runs ({kept} kept from before, {} flown now in {wall:.1} s of wall time \
                     with {} jobs, {:.2} s per run)",
                    rows - kept,
                    shard_file.jobs,
                    wall / (rows - kept).max(1) as f64
                )
            } else {
                format!(
                    "{rows} runs in {wall:.1} s of wall time with {} jobs ({:.2} s per run)",
                    shard_file.jobs,
                    wall / rows.max(1) as f64
                )
            };
            out!("{line}");
            if a.shard.is_some() {
                out!(
                    "shard {shard} written to {}; once every shard has finished: fsw-sim campaign merge {}",
                    summary::shard_path(dir, shard).display(),
                    dir.display()
                );
                return Ok(0);
            }
            let (s, _) = summary::merge(dir).map_err(bad)?;
            summary::write_summary(dir, &s, &line).map_err(bad)?;
            print_campaign(&s, dir);
            Ok(0)
        }
    }
}

/// A campaign's outcome in a few lines.
fn print_campaign(s: &freeflyer::campaign::summary::Summary, dir: &Path) {
    let (lo, hi) = s.interval();
    out!();
    out!(
        "campaign {}: {} of {} runs passed, {:.1} % (95 % Wilson interval {:.1} to {:.1} %)",
        s.campaign,
        s.passed,
        s.runs,
        100.0 * s.passed as f64 / s.runs.max(1) as f64,
        100.0 * lo,
        100.0 * hi
    );
    for (i, c) in s.criteria.iter().enumerate() {
        let failed = s
            .rows
            .iter()
            .filter(|r| r.criteria.get(i).is_some_and(|x| x.verdict == "fail"))
            .count();
        if failed > 0 {
            out!("  {failed:>5} failed {}  ({})", c.label, c.threshold);
        }
    }
    for (r, failed, _) in freeflyer::campaign::report::worst(s).into_iter().take(5) {
        if failed == 0 {
            break;
        }
        out!(
            "  worst: run {} (seed {}), {failed} criteria failed, final mode {}: fsw-sim campaign replay {} {}",
            r.run,
            r.seed,
            r.final_mode,
            dir.display(),
            r.run
        );
    }
    out!(
        "summary: {}, {}; report: {}",
        dir.join("summary.csv").display(),
        dir.join("summary.json").display(),
        dir.join("report.html").display()
    );
}

/// The MCAP magic a log file starts with.
const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Whether a file may be replaced by a log: absent, empty, or an MCAP file. Anything else (a
/// scenario, a robot file, a directory) is refused, so that a slip of `-o` loses nothing.
fn check_replaceable(path: &Path) -> Result<(), String> {
    let Ok(meta) = std::fs::metadata(path) else {
        return Ok(());
    };
    if !meta.is_file() {
        return Err("exists and is not a regular file".into());
    }
    if meta.len() == 0 {
        return Ok(());
    }
    let mut head = [0u8; 8];
    let is_mcap = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
        .is_ok()
        && head == MCAP_MAGIC;
    if is_mcap {
        Ok(())
    } else {
        Err("exists and is not an MCAP log: a log replaces only another log".into())
    }
}

/// Whether `a` and `b` name the same file (through links and `..`); false if either is absent.
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) if x == y => true,
        #[cfg(unix)]
        (Ok(_), Ok(_)) => {
            use std::os::unix::fs::MetadataExt;
            match (std::fs::metadata(a), std::fs::metadata(b)) {
                (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
                _ => false,
            }
        }
        _ => false,
    }
}

/// A file grown past `ulimit -f` sends SIGXFSZ, which kills the process unhandled; handled, the
/// write fails with EFBIG instead and is reported as a write failure (exit 3, the path named).
fn ignore_file_size_signal() {
    #[cfg(unix)]
    {
        let seen = Arc::new(std::sync::atomic::AtomicBool::new(false));
        if let Err(e) = signal_hook::flag::register(signal_hook::consts::SIGXFSZ, seen) {
            eprintln!("fsw-sim: note: handler of SIGXFSZ not installed ({e})");
        }
    }
}

/// The signal that asked the run to stop (0 while none has); a second one ends the process at
/// once.
fn install_stop_signals() -> Arc<AtomicUsize> {
    let signal = Arc::new(AtomicUsize::new(0));
    #[cfg(unix)]
    {
        use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
        let asked = Arc::new(std::sync::atomic::AtomicBool::new(false));
        for sig in [SIGINT, SIGTERM, SIGHUP] {
            // Without handlers a signal would kill the process mid-chunk; with them the loop
            // ends and the log is finished. A failure to install one only loses that nicety.
            let status = i32::from(EXIT_SIGNAL_BASE) + sig;
            let installed =
                signal_hook::flag::register_conditional_shutdown(sig, status, Arc::clone(&asked))
                    .and_then(|_| {
                        signal_hook::flag::register_usize(sig, Arc::clone(&signal), sig as usize)
                    })
                    .and_then(|_| signal_hook::flag::register(sig, Arc::clone(&asked)));
            if let Err(e) = installed {
                eprintln!("fsw-sim: note: handler of signal {sig} not installed ({e})");
            }
        }
    }
    #[cfg(not(unix))]
    {
        let stop = Arc::clone(&signal);
        if let Err(e) = ctrlc::set_handler(move || stop.store(2, Ordering::SeqCst)) {
            eprintln!("fsw-sim: note: Ctrl-C handler not installed ({e})");
        }
    }
    signal
}

/// The address of `--live ADDR`: `HOST:PORT`, a host name resolved (its first address).
fn live_addr(text: &str) -> Result<std::net::SocketAddr, String> {
    use std::net::ToSocketAddrs;
    let bad = |why: String| format!("--live {text}: {why} (give HOST:PORT, e.g. {DEFAULT_LIVE})");
    text.to_socket_addrs()
        .map_err(|e| bad(e.to_string()))?
        .next()
        .ok_or_else(|| bad("the name has no address".into()))
}

fn list() {
    out!("shipped scenarios (fsw-sim --scenario NAME):");
    for (name, _) in BUILTIN {
        match ScenarioFile::builtin(name) {
            Some(Ok(s)) => out!("  {name:<18} {:>5.1} s  {}", s.duration, s.description),
            Some(Err(e)) => out!("  {name:<18} (does not parse: {e})"),
            None => {}
        }
    }
}

fn fly(args: &Args) -> Result<u8, (u8, String)> {
    let bad = |m: String| (EXIT_BAD_INPUT, m);
    if let Some(d) = args.duration {
        freeflyer::scenario::ranges::check("duration", d)
            .map_err(|(_, reason)| bad(format!("--duration {d}: {reason}")))?;
    }
    let live = args
        .live
        .as_deref()
        .map(live_addr)
        .transpose()
        .map_err(bad)?;
    if live.is_some() && args.no_log {
        return Err(bad(
            "--live serves what the log writes: it cannot go with --no-log".into(),
        ));
    }
    let ground = args
        .ground
        .as_deref()
        .map(|g| freeflyer::radio::GroundEndpoint::parse(g, args.ground_remote))
        .transpose()
        .map_err(bad)?;
    let placement = flight::placement(
        args.fsw,
        args.link,
        args.connect.as_deref(),
        args.key_file.clone(),
        args.node.clone(),
        args.firmware.clone(),
    )
    .map_err(bad)?;
    let inputs = Inputs {
        scenario: &args.scenario,
        robot: args.robot.as_deref(),
        options: RunOptions {
            seed: args.seed,
            duration: args.duration,
        },
    };
    // The space link's key, read before the flight computer starts: it is given it too.
    let space = args
        .sdls_key_file
        .as_deref()
        .map(|path| {
            freeflyer::spacelink::read_key_file(path).map(|key| freeflyer::link::SpaceKey {
                key,
                // Above any number an earlier run with this key used: the IVs never repeat.
                first_arsn: std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(1, |d| d.as_micros() as u64),
            })
        })
        .transpose()
        .map_err(bad)?;
    let link = args.space_link.as_deref().map(|m| match m {
        "frames" => freeflyer::scenario::SpaceLinkMode::Frames,
        _ => freeflyer::scenario::SpaceLinkMode::Packets,
    });
    // The outside ground flies the secured link itself.
    let framed_radio = ground.is_some() && link == Some(freeflyer::scenario::SpaceLinkMode::Frames);
    if framed_radio && ground.is_some_and(|g| g.transport != freeflyer::radio::Transport::Udp) {
        return Err(bad(
            "--ground with --space-link frames: transfer frames go by UDP (udp[:TM_ADDR,TC_ADDR]), as Yamcs's frame links do".into(),
        ));
    }
    if framed_radio && args.timeline == "on" {
        return Err(bad(
            "--ground with --space-link frames: the outside ground's COP-1 flies the uplink alone; give --timeline off".into(),
        ));
    }
    let Loaded {
        mut run,
        spec,
        robot_text,
    } = inputs
        .load_linked(&placement, space.as_ref(), link)
        .map_err(|e| match e {
            freeflyer::run::RunError::Sim(freeflyer::sim::SimError::Link(l)) => {
                (EXIT_LINK, format!("the flight computer: {l}"))
            }
            e => bad(e.to_string()),
        })?;
    // The files this run reads, which its log must not replace.
    let builtin = BUILTIN.iter().any(|(n, _)| *n == args.scenario);
    let inputs: Vec<(&str, PathBuf)> = [
        (!builtin).then(|| ("the scenario", PathBuf::from(&args.scenario))),
        args.robot.clone().map(|p| ("the robot file", p)),
    ]
    .into_iter()
    .flatten()
    .collect();

    if !args.no_log {
        let path = args
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("{}.mcap", run.file.name)));
        let flag = if args.out.is_some() { "--out " } else { "log " };
        for (what, input) in &inputs {
            if same_file(&path, input) {
                return Err(bad(format!(
                    "{flag}{}: is {what} of this run; write the log elsewhere",
                    path.display()
                )));
            }
        }
        check_replaceable(&path).map_err(|m| bad(format!("{flag}{}: {m}", path.display())))?;
        let log = RunLog::create_live(
            &path,
            &run.file,
            &spec,
            &robot_text,
            args.seed,
            !args.realtime,
            live,
        )
        .map_err(|e| match e {
            // An address in use or not this machine's is a bad argument, not a log failure.
            tools::LogError::Live { .. } => bad(format!("--live: {e}")),
            e => (EXIT_LOG, e.to_string()),
        })?;
        let shown = std::path::absolute(&path).unwrap_or_else(|_| path.clone());
        out!(
            "logging to {} (written as {} until finished)",
            shown.display(),
            log.partial_path()
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
        );
        run.attach_log(log);
    }
    run.set_timeline(args.timeline == "on");
    if run.space_link().is_some() {
        match &space {
            Some(_) => {}
            None => eprintln!(
                "fsw-sim: the space link is secured with the built-in TEST key, which is public (give --sdls-key-file for a secret one)"
            ),
        }
    } else if args.sdls_key_file.is_some() {
        eprintln!(
            "fsw-sim: --sdls-key-file: this scenario's link carries bare packets (ground_link.space_link = \"packets\"); the key is not used"
        );
    }
    if let Some(dir) = &args.packets {
        run.attach_packets(freeflyer::radio::PacketFiles::create(dir).map_err(bad)?);
    }
    if let Some(g) = ground {
        let radio = if framed_radio {
            let r = freeflyer::radio::Radio::open_framed(g)
                .map_err(|e| bad(format!("--ground: {e}")))?;
            eprintln!(
                "fsw-sim: radio open to the ground, {} (TC and TM transfer frames, COP-1, SDLS AES-256-GCM)",
                r.endpoint()
            );
            r
        } else {
            let r = freeflyer::radio::Radio::open(g).map_err(|e| bad(format!("--ground: {e}")))?;
            eprintln!(
                "fsw-sim: radio open to the ground, {} (bare packets: no frame, no authentication; insecure, for development)",
                r.endpoint()
            );
            r
        };
        run.attach_radio(radio);
    }
    if args.realtime {
        run.sim
            .set_deadline(Some(freeflyer::link::REALTIME_DEADLINE))
            .map_err(|e| (EXIT_LINK, format!("the flight computer: {e}")))?;
    }

    let signal = install_stop_signals();
    // Told only now, so that whoever acts on it finds the signals handled.
    if let Some(addr) = run.log().and_then(|l| l.live_addr()) {
        eprintln!(
            "fsw-sim: live view on ws://{addr} (Foxglove: Open connection → Foxglove WebSocket)"
        );
    }

    out!(
        "flying {} ({}): {:.1} s simulated, seed {}, {}",
        run.file.name,
        run.file.source,
        run.end().as_secs_f64(),
        args.seed,
        if args.realtime {
            "paced by the wall clock"
        } else {
            "lockstep"
        }
    );
    let wall = WallClock::new();
    let started = Instant::now();
    let end_ms = run.end().as_nanos() / 1_000_000;
    let bar = std::io::stdout().is_terminal().then(|| {
        let b = indicatif::ProgressBar::with_draw_target(
            Some(end_ms),
            indicatif::ProgressDrawTarget::stdout(),
        );
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} ms simulated  {msg}",
        ) {
            b.set_style(style.progress_chars("=> "));
        }
        b
    });
    let mut next_line = 0.1;
    while !run.done() && signal.load(Ordering::SeqCst) == 0 {
        run.step();
        if args.realtime {
            wall.sleep_until(run.sim.time());
        }
        let t = run.sim.time();
        if t.as_nanos().is_multiple_of(100_000_000) {
            let frac = t.as_secs_f64() / run.end().as_secs_f64();
            let mode = mode_name(run.ground.view.mode());
            match &bar {
                Some(b) => {
                    b.set_position(t.as_nanos() / 1_000_000);
                    b.set_message(mode);
                }
                None if frac + 1e-9 >= next_line => {
                    out!(
                        "  t = {:6.1} s  ({:3.0} %)  mode {mode}",
                        t.as_secs_f64(),
                        frac * 100.0
                    );
                    next_line += 0.1;
                }
                None => {}
            }
        }
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let wall_s = started.elapsed().as_secs_f64();
    let interrupted = run.sim.time() < run.end() && run.sim.link_error().is_none();
    let finished = run.finish();
    let report = run.report(interrupted);
    print_summary(&report, wall_s);

    let mut code = if report.link_error.is_some() || finished.is_err() {
        if let Err(e) = &finished {
            eprintln!("fsw-sim: the flight computer did not end the run cleanly: {e}");
        }
        EXIT_LINK
    } else if interrupted {
        let sig = signal.load(Ordering::SeqCst);
        EXIT_SIGNAL_BASE.saturating_add(u8::try_from(sig).unwrap_or(0))
    } else if !report.integrity.is_empty() {
        EXIT_INTEGRITY
    } else if report.passed() {
        0
    } else {
        EXIT_FAILED
    };
    if let Some(r) = run.radio() {
        let s = r.stats();
        let (tm, tc) = if r.is_framed() {
            ("TM frames", "TC frames")
        } else {
            ("telemetry packets", "telecommands")
        };
        out!(
            "radio: {} {tm} to the ground system ({} not taken), {} {tc} from it ({} dropped)",
            s.tm_sent,
            s.tm_unsent,
            s.tc_received,
            s.tc_dropped
        );
    }
    if let Some(l) = run.space_link() {
        let s = l.stats();
        if l.is_outside() {
            out!(
                "space link: flown by the outside ground's COP-1; its TC frames read here {}, not readable {} (control commands, damaged or under another key: the robot judges them)",
                s.outside_read,
                s.outside_unread
            );
        } else {
            out!(
                "space link: TC frames {} sent, {} retransmitted, {} acknowledged, {} control; COP-1 timeouts {}, alerts {}",
                s.fop.sent,
                s.fop.retransmitted,
                s.fop.acknowledged,
                s.fop.control,
                s.fop.timeouts,
                s.fop.alerts
            );
        }
        // The robot's end counts on the flight computer; the ground knows them from
        // housekeeping (structure space_link), as of its last report.
        match freeflyer::spacelink::onboard_counts(&run.ground) {
            Some(o) => out!(
                "  on board (housekeeping): {} TC frames in, {} telecommands taken, refused {} damaged, {} unauthenticated, {} replayed, {} by FARM-1 ({} lockouts); {} TM frames sent",
                o.tc_frames,
                o.accepted,
                o.bad_frame,
                o.bad_auth,
                o.replayed,
                o.farm_discarded,
                o.lockouts,
                o.tm_frames
            ),
            None => out!("  on board: no space_link housekeeping report came down"),
        }
        out!(
            "  on ground: {} TM frames taken ({} idle), refused {} damaged, {} unauthenticated, {} replayed",
            s.tm_frames,
            s.idle_frames,
            s.tm_bad_frame,
            s.tm_bad_auth,
            s.tm_replayed
        );
    }
    if let Some(files) = run.take_packets() {
        if let Err(e) = files.finish() {
            eprintln!("fsw-sim: --packets: {e}");
            code = EXIT_LOG;
        } else if let Some(dir) = &args.packets {
            out!("packets: {} (tm.bin, tc.bin)", dir.display());
        }
    }
    if let Some(log) = run.take_log() {
        log.verdict(&report);
        let dropped = log.dropped();
        match log.finish() {
            Ok(stats) => {
                out!(
                    "log: {} ({} messages, {} dropped, {:.1} MB)",
                    stats.path.display(),
                    stats.messages,
                    stats.dropped.max(dropped),
                    std::fs::metadata(&stats.path).map_or(0.0, |m| m.len() as f64 / 1e6)
                );
                if let Some(live) = stats.live {
                    out!(
                        "live view: {} viewers, {} gone before the end (left, or read nothing for {} s and were disconnected)",
                        live.viewers,
                        live.left_early,
                        tools::LIVE_STALL.as_secs()
                    );
                }
            }
            Err(e) => {
                // A broken log goes unnoticed otherwise: its status wins over the verdict's.
                eprintln!("fsw-sim: {e}");
                code = EXIT_LOG;
            }
        }
    }
    if interrupted {
        out!(
            "interrupted at {:.2} s simulated (signal {})",
            report.simulated,
            signal.load(Ordering::SeqCst)
        );
    }
    Ok(code)
}

fn fmt_value(v: Option<f64>, unit: &str) -> String {
    display(v, unit)
}

fn print_summary(r: &Report, wall_s: f64) {
    out!();
    out!(
        "scenario {}: {:.2} s simulated in {:.2} s wall ({:.2} sim s per wall s)",
        r.scenario,
        r.simulated,
        wall_s,
        r.simulated / wall_s.max(1e-9)
    );
    out!();
    out!(
        "  {:<52} {:>16} {:>22}  {:<14}  verdict",
        "criterion",
        "measured",
        "threshold",
        "from"
    );
    for o in &r.outcomes {
        let verdict = match o.verdict {
            Verdict::Pass => "PASS",
            Verdict::Fail => "FAIL",
            Verdict::NotApplicable => "n/a",
        };
        let note = if o.note.is_empty() || o.verdict == Verdict::Pass {
            String::new()
        } else {
            format!("  ({})", o.note)
        };
        out!(
            "  {:<52} {:>16} {:>22}  {:<14}  {verdict}{note}",
            o.label,
            fmt_value(o.measured, o.unit),
            o.threshold,
            o.source.name()
        );
    }
    out!();
    out!(
        "  tip error (tips under control): RMS {}, max {}",
        fmt_value(r.tip_error_rms, "m"),
        fmt_value(r.tip_error_max, "m")
    );
    out!(
        "  base error in station keeping: max {}; base estimate error: max {}",
        fmt_value(r.base_error_max, "m"),
        fmt_value(Some(r.estimate_error_max), "m")
    );
    out!("  gas used by the jets: {:.4} kg", r.gas_used);
    out!(
        "  peak joint torque commanded / applied (N·m): {}",
        (0..r.peak_torque_cmd.len())
            .map(|j| format!(
                "{:.3}/{:.3}",
                r.peak_torque_cmd[j], r.peak_torque_applied[j]
            ))
            .collect::<Vec<_>>()
            .join("  ")
    );
    out!(
        "  commands accepted {}, rejected {}; final mode {}",
        r.commands.0,
        r.commands.1,
        mode_name(r.final_mode)
    );
    if r.unfinished > 0 {
        out!(
            "  {} commands never completed or failed (no final report came down): {}{}",
            r.unfinished,
            r.unfinished_first.join("; "),
            if r.unfinished > r.unfinished_first.len() {
                "; ..."
            } else {
                ""
            }
        );
    }
    if !r.event_counts.is_empty() {
        out!(
            "  events: {}",
            r.event_counts
                .iter()
                .map(|(k, v)| format!("{k} ×{v}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if r.undecodable_events > 0 {
        out!(
            "  {} downlinked events could not be read with the event dictionary",
            r.undecodable_events
        );
    }
    for line in flight::summary_lines(r) {
        out!("{line}");
    }
    out!();
    out!("  rate group   scheduler max exec (downlinked)   fsw tick max (wall, measured)");
    for (i, (name, max_exec)) in r.groups.iter().enumerate() {
        out!(
            "  {name:<12} {:>26.1} µs   {:>10.1} µs",
            max_exec * 1e6,
            r.timing.max_by_group[i] * 1e6
        );
    }
    out!(
        "  slips {}, overruns {} (all groups); housekeeping reports received by structure: {}",
        r.slips,
        r.overruns,
        fsw::pus::HK_STRUCTURES
            .iter()
            .map(|s| format!("{} {}", s.name, r.housekeeping[usize::from(s.sid)]))
            .collect::<Vec<_>>()
            .join(", ")
    );
    out!(
        "  (the lockstep clock reads zero execution time; the last column is the wall time of \
         ticks whose heaviest due group is that one; mean tick {:.1} µs over {} ticks)",
        if r.timing.ticks > 0 {
            r.timing.total / r.timing.ticks as f64 * 1e6
        } else {
            0.0
        },
        r.timing.ticks
    );
    out!();
    let failed: Vec<&str> = r
        .outcomes
        .iter()
        .filter(|o| o.verdict == Verdict::Fail)
        .map(|o| o.label.as_str())
        .collect();
    let unjudged = r
        .outcomes
        .iter()
        .filter(|o| o.verdict == Verdict::NotApplicable)
        .count();
    for line in &r.integrity {
        out!("INTEGRITY: {line}");
    }
    if r.interrupted {
        out!("INTERRUPTED: criteria judged on the part that ran");
    } else if !r.integrity.is_empty() {
        out!(
            "FAILED: the run cannot be trusted ({} integrity failures above); {} of {} criteria \
             failed on what was seen",
            r.integrity.len(),
            failed.len(),
            r.outcomes.len()
        );
    } else if r.outcomes.is_empty() {
        out!("NOT JUDGED: the scenario has no criteria");
    } else if failed.is_empty() && unjudged == r.outcomes.len() {
        out!(
            "NOT JUDGED: the run ended before the window or deadline of every criterion \
             ({unjudged} n/a)"
        );
    } else if failed.is_empty() {
        if unjudged == 0 {
            out!("PASSED: every criterion met");
        } else {
            out!(
                "PASSED: every judged criterion met; {unjudged} n/a (the run ended before \
                 their window or deadline)"
            );
        }
    } else {
        out!("FAILED: {} of {} criteria", failed.len(), r.outcomes.len());
    }
}
