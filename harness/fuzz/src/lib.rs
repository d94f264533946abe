//! A seeded, bounded mutation fuzzer for the parsers that read user files.
//!
//! Each [`Target`] has a seed corpus of real files (the shipped nets, specs, suites, a
//! sample file, a report) and a function that feeds a byte string to the project's own
//! parser — and, where a parse succeeds, to what consumes its result (the CI gate for a
//! report). [`run`] applies 1–8 stacked random mutations (bit flips, interesting bytes,
//! deletions, duplications, insertions of format tokens, truncation, splices between
//! corpus files) to corpus entries and counts inputs, rejections and panics. A panic is a
//! bug: malformed input must come back as an error. Everything is seeded (ChaCha8), so a
//! failing case is replayed by its seed and index.

use std::io::Write;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Feeds one input to a parser: `true` when accepted, `false` when rejected.
pub type ParseFn = Box<dyn Fn(&[u8]) -> bool + Sync>;

/// One parser under test.
pub struct Target {
    pub name: &'static str,
    /// Seed inputs (real files of the format).
    pub corpus: Vec<Vec<u8>>,
    /// Format tokens worth inserting (tags, keys, numbers that stress conversions).
    pub tokens: &'static [&'static str],
    /// Parses one input: `true` when accepted, `false` when rejected with an error.
    pub parse: ParseFn,
}

impl std::fmt::Debug for Target {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Target")
            .field("name", &self.name)
            .field("corpus", &self.corpus.len())
            .finish_non_exhaustive()
    }
}

/// What one run of a target found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Outcome {
    pub inputs: u64,
    pub accepted: u64,
    pub rejected: u64,
    /// (input index, panic message) of the first panics (all are counted).
    pub panics: Vec<(u64, String)>,
    pub panic_count: u64,
}

const NUMBERS: [&str; 12] = [
    "0",
    "-1",
    "1e309",
    "-1e309",
    "NaN",
    "inf",
    "4294967296",
    "18446744073709551616",
    "-0",
    "1e-320",
    "99999999999999999999",
    "0.1",
];

fn mutate(rng: &mut ChaCha8Rng, input: &mut Vec<u8>, tokens: &[&str], other: &[u8]) {
    let rounds = rng.random_range(1..=8);
    for _ in 0..rounds {
        let len = input.len();
        let at = if len == 0 {
            0
        } else {
            rng.random_range(0..len)
        };
        match rng.random_range(0..9) {
            0 if len > 0 => input[at] ^= 1 << rng.random_range(0..8),
            1 if len > 0 => {
                input[at] = *[0u8, 0xff, b'<', b'>', b'"', b'=', b'\n', b'[', b'{', b'-']
                    .get(rng.random_range(0..10))
                    .unwrap_or(&0);
            }
            2 if len > 0 => {
                let n = rng.random_range(1..=len.min(64));
                input.drain(at..(at + n).min(len));
            }
            3 if len > 0 => {
                let n = rng.random_range(1..=(len - at).min(256));
                let chunk = input[at..at + n].to_vec();
                let to = rng.random_range(0..=input.len());
                input.splice(to..to, chunk);
            }
            4 => {
                let pool: &[&str] = if rng.random_bool(0.5) {
                    tokens
                } else {
                    &NUMBERS
                };
                if let Some(t) = pool.get(rng.random_range(0..pool.len().max(1))) {
                    input.splice(at..at, t.bytes());
                }
            }
            5 if len > 0 => input.truncate(at),
            6 if !other.is_empty() => {
                let from = rng.random_range(0..other.len());
                let n = rng.random_range(1..=(other.len() - from).min(512));
                input.splice(at..at, other[from..from + n].iter().copied());
            }
            7 => {
                // A number in place of the digits at a random spot.
                if let Some(start) = (at..len).find(|&k| input[k].is_ascii_digit()) {
                    let end = (start..len)
                        .find(|&k| !input[k].is_ascii_digit() && input[k] != b'.')
                        .unwrap_or(len);
                    let n = NUMBERS[rng.random_range(0..NUMBERS.len())];
                    input.splice(start..end, n.bytes());
                }
            }
            _ if len > 0 => {
                let n = rng.random_range(1..=4);
                for _ in 0..n {
                    input.insert(rng.random_range(0..=input.len()), rng.random());
                }
            }
            _ => input.extend_from_slice(b"<"),
        }
    }
}

/// Runs `cases` mutated inputs through a target (plus every corpus entry unchanged).
pub fn run(target: &Target, cases: u64, seed: u64) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ sim_api::Fnv1a::hash(target.name.as_bytes()));
    let mut out = Outcome::default();
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let feed = |out: &mut Outcome, index: u64, input: &[u8]| {
        out.inputs += 1;
        match catch_unwind(AssertUnwindSafe(|| (target.parse)(input))) {
            Ok(true) => out.accepted += 1,
            Ok(false) => out.rejected += 1,
            Err(payload) => {
                out.panic_count += 1;
                if out.panics.len() < 5 {
                    let message = payload
                        .downcast_ref::<String>()
                        .cloned()
                        .or_else(|| payload.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                        .unwrap_or_else(|| "non-string panic".into());
                    out.panics.push((index, message));
                }
            }
        }
    };
    for entry in &target.corpus {
        feed(&mut out, u64::MAX, entry);
    }
    let n = target.corpus.len().max(1);
    let empty = Vec::new();
    for index in 0..cases {
        let base = target.corpus.get(rng.random_range(0..n)).unwrap_or(&empty);
        let other = target.corpus.get(rng.random_range(0..n)).unwrap_or(&empty);
        let mut input = base.clone();
        mutate(&mut rng, &mut input, target.tokens, other);
        feed(&mut out, index, &input);
    }
    std::panic::set_hook(previous);
    out
}

/// The input `run` fed a target at `index` (same seed): to replay a panic.
pub fn input_at(target: &Target, seed: u64, index: u64) -> Vec<u8> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ sim_api::Fnv1a::hash(target.name.as_bytes()));
    let n = target.corpus.len().max(1);
    let empty = Vec::new();
    let mut input = Vec::new();
    for _ in 0..=index {
        let base = target.corpus.get(rng.random_range(0..n)).unwrap_or(&empty);
        let other = target.corpus.get(rng.random_range(0..n)).unwrap_or(&empty);
        input = base.clone();
        mutate(&mut rng, &mut input, target.tokens, other);
    }
    input
}

fn read_all(paths: &[PathBuf]) -> Vec<Vec<u8>> {
    paths.iter().filter_map(|p| std::fs::read(p).ok()).collect()
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    // Writing to a Vec cannot fail.
    let _ = enc.write_all(bytes);
    enc.finish().unwrap_or_default()
}

/// A small sample file, built with the writer itself.
fn sample_file() -> Vec<u8> {
    let header = samples::SampleHeader {
        feature_names: (0..10).map(|k| format!("f{k}")).collect(),
        history: 2,
        scenes: vec![samples::SceneInfo {
            id: "s".into(),
            family: "f".into(),
            regulation: "r".into(),
        }],
        count: 0,
        provenance: serde_json::json!({"fuzz": true}),
    };
    let sample = |nodes: u16| samples::Sample {
        scene: 0,
        run: 0,
        time: 1.0,
        nodes,
        interactive: nodes > 1,
        event_kind: 0,
        class: 0,
        y: [1.0, 2.0, 3.0],
        features: vec![0.5; usize::from(nodes) * 20],
        mask: vec![1; usize::from(nodes) * 2],
    };
    // A name of its own per call: tests on parallel threads build the corpus at once, and
    // a shared name let one thread read (or delete) the file another was writing.
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let path =
        std::env::temp_dir().join(format!("diabench-fuzz-{}-{call}.diab", std::process::id()));
    let bytes = samples::write(&path, &header, &[sample(1), sample(3), sample(2)])
        .ok()
        .and_then(|()| std::fs::read(&path).ok())
        .unwrap_or_default();
    let _ = std::fs::remove_file(&path);
    bytes
}

/// The first `rows` result rows of a report (a small corpus entry, fast to parse).
fn trimmed_report(text: &[u8], rows: usize) -> Vec<u8> {
    let Ok(mut v) = serde_json::from_slice::<serde_json::Value>(text) else {
        return Vec::new();
    };
    if let Some(list) = v["results"].as_array_mut() {
        list.truncate(rows);
    }
    serde_json::to_vec_pretty(&v).unwrap_or_default()
}

/// Every parser that reads a user file, with its corpus from the repository at `root`.
pub fn targets(root: &Path) -> Vec<Target> {
    let nets = read_all(&[root.join("sumo_nets/t_priority_stop/scene.net.xml")]);
    let mut gz_nets: Vec<Vec<u8>> = nets.iter().map(|n| gzip(n)).collect();
    gz_nets.extend(nets.iter().cloned());
    let specs = read_all(&[
        root.join("scenarios/roundabout.toml"),
        root.join("scenarios/t-intersection.toml"),
        root.join("scenarios/cross.toml"),
        root.join("scenarios/merge.toml"),
    ]);
    let suites = read_all(&[
        root.join("scenarios/suites/ci.toml"),
        root.join("scenarios/suites/default.toml"),
    ]);
    let configs = read_all(&[root.join("sumo_nets/t_priority_stop/scene.sumocfg")]);
    let baseline_text =
        std::fs::read(root.join("scenarios/suites/ci.baseline.json")).unwrap_or_default();
    let report = trimmed_report(&baseline_text, 6);
    let baseline: serde_json::Value = serde_json::from_slice(&report).unwrap_or_default();
    let net_origin = root.join("fuzz.net.xml");
    let spec_origin = root.join("scenarios/fuzz.toml");
    let suite_origin = root.join("scenarios/suites/fuzz.toml");
    vec![
        Target {
            name: "net.xml",
            corpus: nets,
            tokens: &[
                "<edge ",
                "<lane ",
                "<junction ",
                "<connection ",
                "<request ",
                "<tlLogic ",
                "<phase ",
                "shape=\"",
                "index=\"",
                "via=\"",
                "response=\"",
                "foes=\"",
                "linkIndex=\"",
                "/>",
                "</net>",
                "&amp;",
                "\"\"",
            ],
            // A net that parses must also build a map (the next stage reads it).
            parse: Box::new(move |b| match sumo_net::Net::from_bytes(b, &net_origin) {
                Ok(net) => {
                    let _ = scene::Map::build(&net, scene::MapConfig::default());
                    true
                }
                Err(_) => false,
            }),
        },
        Target {
            name: "net.xml.gz",
            corpus: gz_nets,
            tokens: &["\u{1f}", "\0\0\0\0", "\u{ff}"],
            parse: Box::new({
                let origin = root.join("fuzz.net.xml.gz");
                move |b| sumo_net::Net::from_file_bytes(b, &origin).is_ok()
            }),
        },
        Target {
            name: "spec.toml",
            corpus: specs,
            tokens: &[
                "family = ",
                "regulations = [",
                "count = ",
                "[geometry]",
                "legs = [",
                "seed = ",
                "duration_s = ",
                "\"",
                "]",
                "=",
                "\n[",
                "inf",
                "nan",
            ],
            parse: Box::new(move |b| {
                scenario_gen::Spec::parse(&String::from_utf8_lossy(b), &spec_origin).is_ok()
            }),
        },
        Target {
            name: "suite.toml",
            corpus: suites,
            tokens: &[
                "[[set]]",
                "role = \"in-domain\"",
                "pairs_with = ",
                "spec = \"../roundabout.toml\"",
                "[training]",
                "max_growth = ",
                "max_samples = ",
                "count = ",
                "\"",
            ],
            parse: Box::new(move |b| {
                scenario_gen::Suite::parse(&String::from_utf8_lossy(b), &suite_origin).is_ok()
            }),
        },
        Target {
            name: ".sumocfg",
            corpus: configs,
            tokens: &[
                "<net-file value=\"",
                "<route-files value=\"",
                "<additional-files v=\"",
                "<configuration>",
                "</configuration>",
                "<!--",
                "-->",
                "&lt;",
            ],
            parse: Box::new(|b| sumo_net::SumoConfig::parse(&String::from_utf8_lossy(b)).is_ok()),
        },
        Target {
            name: ".diab",
            corpus: vec![sample_file()],
            tokens: &[
                "DIAB1\n",
                "\u{ff}\u{ff}\u{ff}\u{7f}",
                "\0\0",
                "{\"count\":99999999}",
            ],
            parse: Box::new(|b| samples::parse(b).is_ok()),
        },
        Target {
            name: "report.json",
            corpus: vec![report],
            tokens: &[
                "null",
                "\"value\": ",
                "\"ci\": [",
                "\"metrics\": {",
                "\"results\": [",
                "1e999",
                "\"accuracy\"",
                "\"std_t\"",
                "[]",
                "{}",
            ],
            parse: Box::new(
                move |b| match serde_json::from_slice::<serde_json::Value>(b) {
                    Ok(v) => {
                        let _ = bench::gate::regressions(&v, &baseline, 0.02);
                        let _ = bench::gate::regressions(&baseline, &v, 0.02);
                        true
                    }
                    Err(_) => false,
                },
            ),
        },
    ]
}

/// The repository root, from this crate's manifest directory.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Inputs per parser in `make test` (`make fuzz` runs 10⁶ through the binary).
    fn cases() -> u64 {
        std::env::var("DIABENCH_FUZZ_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(100_000)
    }

    #[test]
    fn every_corpus_entry_is_accepted_as_it_is() {
        for t in targets(&repo_root()) {
            assert!(!t.corpus.is_empty(), "{}: empty corpus", t.name);
            for entry in &t.corpus {
                assert!((t.parse)(entry), "{}: a corpus file is rejected", t.name);
            }
        }
    }

    #[test]
    fn no_parser_panics_on_mutated_input() {
        let cases = cases();
        let mut failures = Vec::new();
        for t in targets(&repo_root()) {
            let o = run(&t, cases, 2026);
            eprintln!(
                "fuzz {}: {} inputs, {} accepted, {} rejected, {} panics",
                t.name, o.inputs, o.accepted, o.rejected, o.panic_count
            );
            assert!(o.rejected > 0, "{}: no mutation was rejected", t.name);
            if o.panic_count > 0 {
                failures.push(format!("{}: {:?}", t.name, o.panics));
            }
        }
        assert!(failures.is_empty(), "panics: {failures:#?}");
    }

    #[test]
    fn a_huge_finite_coordinate_is_an_error_not_a_nan_length() {
        // Found by `make fuzz`: 0.1e309 parses as a finite 1e308, whose square overflows,
        // and the map's Frenet lines came out NaN (a panic in clamp).
        let net =
            std::fs::read_to_string(repo_root().join("sumo_nets/t_priority_stop/scene.net.xml"))
                .expect("net");
        let shape = "shape=\"3.20,0.96 0.60,-0.60";
        assert!(net.contains(shape));
        let bad = net.replacen(shape, "shape=\"3.20,0.96 0.1e309,-0.60", 1);
        let err = sumo_net::Net::from_bytes(bad.as_bytes(), Path::new("bad.net.xml"))
            .expect_err("refused")
            .to_string();
        assert!(
            err.contains("bad.net.xml") && err.contains("bad point"),
            "{err}"
        );
        // Also found: a negative lane length ran a Frenet frame backwards.
        let lane = "length=\"192.80\"";
        assert!(net.contains(lane));
        let bad = net.replacen(lane, "length=\"-1192.80\"", 1);
        let err = sumo_net::Net::from_bytes(bad.as_bytes(), Path::new("bad.net.xml"))
            .expect_err("refused")
            .to_string();
        assert!(err.contains("negative"), "{err}");
    }

    #[test]
    fn a_panicking_parser_is_caught_and_counted() {
        let t = Target {
            name: "panics",
            corpus: vec![b"ok".to_vec()],
            tokens: &[],
            parse: Box::new(|b| {
                assert!(b != b"ok", "planted");
                false
            }),
        };
        let o = run(&t, 10, 1);
        assert!(o.panic_count >= 1, "{o:?}");
        assert!(o.panics[0].1.contains("planted"));
    }
}
