//! The exported dictionary: the shipped Yamcs copy is what the tables give today, the XTCE is
//! valid against the OMG XTCE 1.2 schema, and a decoder that is not the project's own reads
//! the flight software's packets with it to the same values as the ground station.
//!
//! The schema and the second decoder come from the `space-packet-parser` Python package (its
//! bundled copy of the OMG `SpaceSystem.xsd`, validated offline with lxml). Without a Python
//! that imports it (`FREEFLYER_PYTHON`, default `python3`) those tests say they skipped and
//! why, and pass; with `FREEFLYER_REQUIRE_XTCE=1` (CI, once it installed the package) they
//! fail instead.

use std::path::{Path, PathBuf};
use std::process::Command;

use freeflyer::dictionary;
use freeflyer::radio::PacketFiles;
use freeflyer::run::{Run, RunOptions};
use freeflyer::scenario::ScenarioFile;
use fsw::pus::{Report, decode_tm};
use plant::RobotSpec;

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("ground/yamcs/src/main/yamcs/mdb")
        .join(name)
}

#[test]
fn the_shipped_mission_database_is_the_tables_of_today() {
    for (file, text, format) in [
        ("freeflyer.xml", dictionary::xtce(), "xtce"),
        (
            "freeflyer-events.json",
            dictionary::yamcs_events(),
            "yamcs-events",
        ),
    ] {
        let path = shipped(file);
        let on_disk =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(
            on_disk == text,
            "{} differs from the tables: regenerate it with `fsw-sim dictionary --format {format} -o {}`",
            path.display(),
            path.display()
        );
    }
    // The event templates are JSON Yamcs reads: one per event, each naming only parameters
    // the database has.
    let events: serde_json::Value = serde_json::from_str(&dictionary::yamcs_events()).unwrap();
    let xtce = dictionary::xtce();
    let list = events.as_array().unwrap();
    assert_eq!(list.len(), fsw::events::SPECS.len());
    for e in list {
        let t = e["template"].as_str().unwrap();
        for name in t.split('{').skip(1).map(|s| &s[..s.find('}').unwrap()]) {
            assert!(
                xtce.contains(&format!("Parameter name=\"{name}\"")),
                "template {t} names {name}, which the database lacks"
            );
        }
    }
}

#[test]
fn the_shipped_displays_and_stacks_name_what_the_database_has() {
    // The operator's parameter tables and command stacks beside the instance name parameters,
    // commands, arguments and enumeration values of today's tables (the Yamcs test checks Yamcs
    // serves them); a renamed point or command must be renamed there too.
    let xtce = dictionary::xtce();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("ground/yamcs/src/main/yamcs");
    let has = |kind: &str, name: &str| xtce.contains(&format!("<{kind} name=\"{name}\""));
    let mut checked = 0;
    for bucket in ["displays", "stacks"] {
        for e in std::fs::read_dir(root.join(bucket)).unwrap() {
            let path = e.unwrap().path();
            let file: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&path).unwrap())
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let local = |q: &str| {
                q.strip_prefix("/freeflyer/")
                    .unwrap_or_else(|| panic!("{}: {q} is not in /freeflyer", path.display()))
                    .to_string()
            };
            let mut parameters: Vec<String> = Vec::new();
            for p in file["parameters"].as_array().into_iter().flatten() {
                parameters.push(local(p.as_str().unwrap()));
            }
            for step in file["steps"].as_array().into_iter().flatten() {
                for p in step["parameters"].as_array().into_iter().flatten() {
                    parameters.push(local(p["parameter"].as_str().unwrap()));
                }
                let Some(c) = step["name"].as_str() else {
                    continue;
                };
                let c = local(c);
                let start = xtce
                    .find(&format!("<MetaCommand name=\"{c}\""))
                    .unwrap_or_else(|| panic!("{}: no command {c}", path.display()));
                let body = &xtce[start..start + xtce[start..].find("</MetaCommand>").unwrap()];
                for a in step["arguments"].as_array().into_iter().flatten() {
                    let name = a["name"].as_str().unwrap();
                    assert!(
                        body.contains(&format!("<Argument name=\"{name}\"")),
                        "{}: {c} has no argument {name}",
                        path.display()
                    );
                    if let Some(label) = a["value"].as_str() {
                        assert!(
                            xtce.contains(&format!("label=\"{label}\"")),
                            "{}: {c}'s {name} = {label} is no enumeration value",
                            path.display()
                        );
                    }
                    checked += 1;
                }
                checked += 1;
            }
            assert!(
                !parameters.is_empty() || checked > 0,
                "{} names nothing",
                path.display()
            );
            for p in parameters {
                assert!(has("Parameter", &p), "{}: no parameter {p}", path.display());
                checked += 1;
            }
        }
    }
    println!("displays and stacks: {checked} names, each in the database");
    assert!(checked > 40, "{checked}");
}

fn required() -> bool {
    std::env::var("FREEFLYER_REQUIRE_XTCE").is_ok_and(|v| v == "1")
}

/// A Python that imports `space_packet_parser`, or why there is none.
fn python() -> Result<String, String> {
    let py = std::env::var("FREEFLYER_PYTHON").unwrap_or_else(|_| "python3".into());
    match Command::new(&py)
        .args(["-c", "import space_packet_parser"])
        .output()
    {
        Ok(o) if o.status.success() => Ok(py),
        Ok(o) => Err(format!(
            "{py} cannot import space_packet_parser ({})",
            String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("")
        )),
        Err(e) => Err(format!("{py} does not run ({e})")),
    }
}

fn skip(what: &str, why: &str) {
    assert!(!required(), "FREEFLYER_REQUIRE_XTCE=1, but {why}");
    println!("SKIPPED {what}: {why}");
    eprintln!("SKIPPED {what}: {why}");
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("freeflyer-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

const VALIDATE: &str = r#"
import sys, space_packet_parser as spp
r = spp.validate_xtce(sys.argv[1], level="schema", raise_on_error=False, print_results=False,
                      allow_schema_download=False)
for e in r.errors:
    print(e)
print("VALID" if r.valid else "INVALID")
"#;

#[test]
fn the_xtce_is_valid_against_the_xtce_1_2_schema() {
    let py = match python() {
        Ok(p) => p,
        Err(why) => return skip("the XTCE schema test", &why),
    };
    let dir = scratch("xtce-schema");
    let path = dir.join("freeflyer.xml");
    std::fs::write(&path, dictionary::xtce()).unwrap();
    let out = Command::new(&py)
        .args(["-c", VALIDATE])
        .arg(&path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success() && text.trim_end().ends_with("VALID") && !text.contains("INVALID"),
        "not valid against XTCE 1.2:\n{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A copy with an encoding the schema does not know is refused: the validation can fail.
    let broken = dictionary::xtce().replacen("IEEE754_1985", "IEEE754_2085", 1);
    std::fs::write(&path, broken).unwrap();
    let out = Command::new(&py)
        .args(["-c", VALIDATE])
        .arg(&path)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("INVALID"));
    let _ = std::fs::remove_dir_all(dir);
    println!(
        "XTCE valid against the OMG XTCE 1.2 schema ({} bytes)",
        dictionary::xtce().len()
    );
}

/// Decodes every packet of argv[2] with the XTCE in argv[1]: one JSON object a line.
const DECODE: &str = r#"
import sys, json, warnings, space_packet_parser as spp
warnings.simplefilter("ignore")
d = spp.load_xtce(sys.argv[1])
for p in spp.ccsds_generator(open(sys.argv[2], "rb").read()):
    pk = d.parse_bytes(bytes(p), root_container_name="ccsds")
    print(json.dumps({k: (v.hex() if isinstance(v, bytes) else v) for k, v in pk.items()}))
"#;

#[test]
fn a_second_decoder_reads_the_packets_with_the_xtce_as_the_ground_station_does() {
    let py = match python() {
        Ok(p) => p,
        Err(why) => return skip("the XTCE decode test", &why),
    };
    let dir = scratch("xtce-decode");
    // Station keeping with a slew and refusals: housekeeping, events, verifications.
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let file = ScenarioFile::builtin("station-keep").unwrap().unwrap();
    let opts = RunOptions {
        seed: 3,
        duration: Some(8.0),
    };
    let mut run = Run::new(file, &spec, &opts).unwrap();
    run.attach_packets(PacketFiles::create(&dir).unwrap());
    run.run_to_end();
    run.take_packets().unwrap().finish().unwrap();
    let tm = std::fs::read(dir.join("tm.bin")).unwrap();
    let xtce = dir.join("freeflyer.xml");
    std::fs::write(&xtce, dictionary::xtce()).unwrap();
    let out = Command::new(&py)
        .args(["-c", DECODE])
        .arg(&xtce)
        .arg(dir.join("tm.bin"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let theirs: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();

    // Ours: the packets as the ground station reads them, split on their declared length.
    let mut ours = Vec::new();
    let mut at = 0;
    while at + 6 <= tm.len() {
        let n = usize::from(u16::from_be_bytes([tm[at + 4], tm[at + 5]])) + 7;
        ours.push(
            decode_tm(
                &tm[at..at + n],
                freeflyer::sim::time_origin(freeflyer::sim::DEFAULT_EPOCH_NS),
            )
            .unwrap(),
        );
        at += n;
    }
    assert_eq!(at, tm.len());
    assert_eq!(theirs.len(), ours.len(), "packets");

    let (mut values, mut events, mut verifications) = (0, 0, 0);
    for (t, o) in theirs.iter().zip(&ours) {
        assert_eq!(t["ccsds_seq_count"], u64::from(o.seq), "{t}");
        // On-board time, TAI since 1970: whole seconds exact, the fraction to a nanosecond.
        let ns = o.obt.as_nanos();
        assert_eq!(t["obt_seconds"].as_u64(), Some(ns / 1_000_000_000), "{t}");
        let frac = (ns % 1_000_000_000) as f64 / 1e9;
        assert!(
            (t["obt_fraction"].as_f64().unwrap() - frac).abs() < 1e-9,
            "{t}"
        );
        match o.report {
            Report::Housekeeping { sid, values: v } => {
                assert_eq!(t["hk_sid"], u64::from(sid));
                let s = &fsw::pus::HK_STRUCTURES[usize::from(sid)];
                for (p, v) in s.points.iter().zip(v) {
                    let name = p.spec().name;
                    let got = &t[name];
                    if name == "mode" {
                        let m = fsw::modes::Mode::from_u8(v as u8).unwrap();
                        assert_eq!(got, m.name(), "{name} in {t}");
                    } else {
                        assert_eq!(got.as_f64(), Some(v), "{name} in {t}");
                    }
                    values += 1;
                }
            }
            Report::Event(e) => {
                assert_eq!(t["event_id"], e.id().name(), "{t}");
                assert_eq!(t["event_suppressed"], u64::from(e.suppressed), "{t}");
                events += 1;
            }
            Report::Verification { request, .. } => {
                assert_eq!(t["tc_seq_count"], u64::from(request.seq()), "{t}");
                assert_eq!(t["pus_service"], 1);
                verifications += 1;
            }
            _ => {}
        }
    }
    assert!(values > 1000 && events > 0 && verifications > 0);
    println!(
        "space-packet-parser read {} packets with the XTCE: {values} housekeeping values, {events} events, {verifications} verifications, all equal to the ground station's",
        theirs.len()
    );
    let _ = std::fs::remove_dir_all(dir);
}

const COSMOS: &str = r#"
import sys
from openc3.packets.packet_config import PacketConfig
pc = PacketConfig()
pc.process_file(sys.argv[1], "FREEFLYER")
for w in pc.warnings:
    print("WARNING", w)
print(len(pc.telemetry["FREEFLYER"]), len(pc.commands["FREEFLYER"]))
"#;

#[test]
fn openc3_reads_the_cosmos_definitions() {
    // The `openc3` package is not installed by CI (heavy): skipped there, said so.
    let py = std::env::var("FREEFLYER_PYTHON").unwrap_or_else(|_| "python3".into());
    let has = Command::new(&py)
        .args(["-c", "import openc3.packets.packet_config"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has {
        println!("SKIPPED the COSMOS test: {py} cannot import openc3");
        eprintln!("SKIPPED the COSMOS test: {py} cannot import openc3");
        return;
    }
    let dir = scratch("cosmos");
    let path = dir.join("cmd_tlm.txt");
    std::fs::write(&path, dictionary::cosmos()).unwrap();
    let out = Command::new(&py)
        .args(["-c", COSMOS])
        .arg(&path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!text.contains("WARNING"), "{text}");
    // Housekeeping structures, six verification reports, events, the parameter report; commands.
    let tlm = fsw::pus::HK_STRUCTURES.len() + 6 + fsw::events::SPECS.len() + 1;
    assert_eq!(
        text.trim(),
        format!("{tlm} {}", fsw::cmd::SPECS.len()),
        "packets read by openc3"
    );
    let _ = std::fs::remove_dir_all(dir);
}
