//! The integration tests: one binary, against the real SUMO from the pinned wheels.
//!
//! Table of contents:
//! - `bench`      — the benchmark on the CI suite: 1 vs 2 workers, resume, a worker killed
//!   mid-run, the gate, errors, two shards merged by `diabench report`; a tiny suite that trains its zero-shot, mlp3 and in-domain
//!   models and reports the transfer gap and example plots; a scene worker scores every
//!   labelled frame.
//! - `model`      — `diabench train` and `score` on real extracted samples; seeded training
//!   reproducible across processes (SGN and mlp3); bad inputs.
//! - `net_parser` — every network shipped with SUMO parses; counts agree with an
//!   independent reader and with hand counts; broken files give positioned errors.
//! - `bridge`     — libsumo in-process: start/step/read/close, determinism, restart, and
//!   typed errors (missing net, bad route, unknown vehicle, a second session).
//! - `closed_loop` — `run --closed-loop`: on a hand-built conflict a predictor saying
//!   "passes ahead" stops the planner, a wrong "passes behind" goes (PET < 1 s, hard
//!   braking imposed); deterministic; SUMO's drivers collide with nobody on the CI scenes.
//! - `compare`    — `diabench compare` on CI-suite reports: a report against itself (no
//!   differences, the same bytes twice), another suite (exit 1 naming it), a model change
//!   (only its rows, paired intervals), the golden baseline (no runs: no intervals),
//!   three reports (a leaderboard), unreadable inputs.
//! - `cli`        — the `diabench` binary: doctor, net, simulate, exit codes and messages.
//! - `extract`    — leaders of insertion events against SUMO's own lane occupancy, on
//!   every family and SUMO's example nets; 1 vs 2 rayon threads give identical bytes.
//! - `oracle`     — insertion events against SUMO itself (conflict-zone passing orders,
//!   lane entries, getLeader/getFollower at lane changes) on every family × regulation
//!   and on SUMO's ramp, two signalised grids and an OSM import: ≥ 99.5 % found and
//!   leaders; `diabench validate` prints the table and writes JSON.
//! - `generate`   — scenario-gen: every family × regulation validates in SUMO, runs like
//!   plain `sumo`, is byte-reproducible; sampled nets over many seeds; specs and suites;
//!   the default suite's draw that gridlocks is redrawn, its reason recorded.
//! - `py_predictor` — Python predictors in the loop: the numpy `cv` and `nearest` of the
//!   `diabench` package give the Rust rows exactly (random graphs in process; the CI
//!   suite through `bench`); raising, wrong-shape, NaN and wrong-dtype answers fail their
//!   scene naming what was expected (bench exits 3); an unimportable class exits 1
//!   before any scene; a suite's `[[predictor]]` table reaches every worker with its
//!   keyword arguments.
//! - `python_api` — the `diabench` package's unittests (tests/python): `load_report`
//!   against the CI baseline's report.json row by row, filters, DataFrames, bad files;
//!   `diabench.generate`/`run`/`bench`/`check` on the binary under test — predictor
//!   classes and instances score exactly as the built-in `cv`, what cannot travel is
//!   refused before any scene, README "From Python" runs and gives the baseline's rows.
//! - `ray`        — `bench --ray` on a head and a worker node started on 127.0.0.1 and on
//!   `--ray local`: the local run's report and run results; a task whose worker is
//!   killed mid-run is retried; a second driver resumes; an unreachable head fails fast.
//! - `export`     — `diabench export` on sample files written without SUMO: plain
//!   `numpy.load` and `diabench.data.load_npz` read every array back exactly; a
//!   truncated or mismatched input fails naming it and leaves no output.
//! - `external`   — a suite set of the user's own scenes (`scenes = "DIR"`): the shipped
//!   arterial runs as its own family, regulation read from the net; a folder without a
//!   runnable scene, or with a net SUMO rejects, fails naming it.
//! - `map`        — reference paths and points against SUMO's conflict zones and lane
//!   positions on every family × regulation; every shipped net builds a map.
//! - `shipped`    — the shipped models' training set regenerated and extracted with
//!   this code has the samples digest they record; the prior refits from it exactly
//!   (the SGN and mlp3 byte for byte: `make reproduce-models`).
//! - `search`     — `diabench search` on a small T-intersection space: its outputs, the
//!   worst point replays to the same objective, the same seed finds the same points;
//!   bad spaces exit 1 naming the file, line and field.
//! - `deadlock`   — a signalised ring that gridlocks, run as an external scene, ends
//!   minutes in with the deadlock in timing.json and metrics.json; under light demand
//!   the same ring empties with none.

mod bench;
mod bridge;
mod cli;
mod closed_loop;
mod compare;
mod deadlock;
mod export;
mod external;
mod extract;
mod generate;
mod map;
mod model;
mod net_parser;
mod oracle;
mod py_predictor;
mod python_api;
mod ray;
mod search;
mod shipped;
