//! The speed table of a report (`diabench speed`, `make bench-speed`): where the
//! in-the-loop time goes, per stage in seconds, in µs per vehicle-step, and as a ratio to
//! the plain `sumo` binary simulating the same scenes — the figures the speed targets
//! are stated in — and the distribution of per-step batch sizes.

use std::collections::BTreeMap;
use std::fmt::Write;

/// The stages of a run's wall time, in the loop's order: (timing key, what it is). Every
/// second of `wall_s` is in one of them or in the per-predictor `prediction_s.<name>`
/// (placed after `graph_building_s`); what is left is the loop's own bookkeeping, which
/// the table shows as "unattributed".
pub const STAGES: [(&str, &str); 13] = [
    ("setup_s", "reading the net, building the map"),
    ("sumo_start_s", "starting SUMO on the scene"),
    ("sumo_step_s", "libsumo step (in the loop)"),
    ("state_read_s", "state read through the bridge"),
    ("bridge_other_s", "the bridge's other work in the step call"),
    ("extraction_s", "extraction (and labelling)"),
    ("input_sampling_s", "sampling inputs for the domain shift"),
    ("graph_building_s", "building the predictors' graphs"),
    (
        "prediction_store_s",
        "storing predictions until their labels",
    ),
    ("scoring_s", "scoring labelled frames"),
    ("keeping_s", "keeping examples and drill-down frames"),
    ("sumo_close_s", "closing SUMO"),
    // Reports before every stage was named: kept so their table still reads.
    ("prediction_and_scoring_s", ""),
];

/// The table for a report's `timing` (summed over its test runs).
pub fn table(timing: &BTreeMap<String, f64>) -> String {
    let get = |k: &str| timing.get(k).copied().unwrap_or(f64::NAN);
    let vehicle_steps = get("vehicle_steps");
    let mut out = String::new();
    stage_table(
        &stage_rows(timing, ""),
        vehicle_steps,
        get("plain_sumo_wall_s"),
        &mut out,
    );
    let _ = writeln!(
        out,
        "\n{vehicle_steps:.0} vehicle-steps over {:.0} steps.",
        get("steps")
    );
    no_predictor_table(timing, &mut out);
    batch_table(timing, &mut out);
    out
}

/// The rows of one table: plain sumo, every stage the timing has (the predictors after
/// the graphs), the harness-alone subtotal, the named stages' sum, what is left of the
/// wall, and the wall. `prefix`: `""` or `"no_predictors."`.
fn stage_rows(timing: &BTreeMap<String, f64>, prefix: &str) -> Vec<(String, f64)> {
    let get = |k: &str| timing.get(&format!("{prefix}{k}")).copied();
    let mut rows: Vec<(String, f64)> = vec![(
        "plain `sumo` binary, same scenes and time".into(),
        get("plain_sumo_wall_s").unwrap_or(f64::NAN),
    )];
    let predictors: Vec<(String, f64)> = timing
        .iter()
        .filter_map(|(k, v)| {
            let name = k.strip_prefix(prefix)?.strip_prefix("prediction_s.")?;
            Some((format!("predictor `{name}`"), *v))
        })
        .collect();
    let itemised = get("graph_building_s").is_some();
    let mut named = 0.0;
    for (key, label) in STAGES {
        // An old report's lump of prediction and scoring, or the itemised stages.
        let lump = key == "prediction_and_scoring_s";
        if lump && itemised {
            continue;
        }
        if let Some(v) = get(key) {
            rows.push((
                if lump {
                    "prediction and scoring".into()
                } else {
                    label.into()
                },
                v,
            ));
            named += v;
        }
        if key == "extraction_s" {
            let harness = ["sumo_step_s", "state_read_s", "extraction_s"]
                .map(|k| get(k).unwrap_or(f64::NAN))
                .iter()
                .sum();
            rows.push(("harness alone (step + read + extraction)".into(), harness));
        }
        if key == "graph_building_s" && itemised {
            named += predictors.iter().map(|(_, v)| v).sum::<f64>();
            rows.extend(predictors.iter().cloned());
        }
    }
    let wall = get("wall_s").unwrap_or(f64::NAN);
    if !itemised {
        // An old report: its predictors were part of the lump.
        rows.extend(predictors);
    } else {
        rows.push(("named stages, summed".into(), named));
        rows.push(("unattributed (wall − named stages)".into(), wall - named));
    }
    rows.push(("in-the-loop wall".into(), wall));
    rows
}

/// The harness measured alone: the stages of the runs without predictors (the report's
/// `no_predictors.*`, its training-family reference runs).
fn no_predictor_table(timing: &BTreeMap<String, f64>, out: &mut String) {
    let Some(runs) = timing.get("no_predictors.runs") else {
        return;
    };
    let get = |k: &str| {
        timing
            .get(&format!("no_predictors.{k}"))
            .copied()
            .unwrap_or(f64::NAN)
    };
    let (vehicle_steps, plain) = (get("vehicle_steps"), get("plain_sumo_wall_s"));
    let _ = writeln!(
        out,
        "\nThe harness alone, in the {runs:.0} runs without predictors (the reference runs, \
         {vehicle_steps:.0} vehicle-steps):\n"
    );
    stage_table(
        &stage_rows(timing, "no_predictors."),
        vehicle_steps,
        plain,
        out,
    );
}

/// Steps by the number of frames in their batch.
fn batch_table(timing: &BTreeMap<String, f64>, out: &mut String) {
    let bins: Vec<(&String, &f64)> = timing
        .iter()
        .filter(|(k, _)| k.starts_with("batch_frames."))
        .collect();
    if bins.is_empty() {
        return;
    }
    let total: f64 = bins.iter().map(|(_, v)| **v).sum();
    let _ = writeln!(out, "\nFrames per step's batch (steps with frames):\n");
    let _ = writeln!(out, "| frames | steps | share |");
    let _ = writeln!(out, "|---|---|---|");
    // In bin order, not the map's string order.
    let mut sorted = bins;
    sorted.sort_by_key(|(k, _)| {
        k.trim_start_matches("batch_frames.")
            .split(['-', '+'])
            .next()
            .and_then(|lo| lo.parse::<u64>().ok())
            .unwrap_or(u64::MAX)
    });
    for (k, v) in sorted {
        let _ = writeln!(
            out,
            "| {} | {v:.0} | {:.1} % |",
            k.trim_start_matches("batch_frames."),
            100.0 * v / total.max(1.0)
        );
    }
}

/// Rows of (stage, seconds) in seconds, µs per vehicle-step and × plain sumo.
fn stage_table(rows: &[(String, f64)], vehicle_steps: f64, plain: f64, out: &mut String) {
    let _ = writeln!(
        out,
        "| stage | seconds | µs per vehicle-step | × plain sumo |"
    );
    let _ = writeln!(out, "|---|---|---|---|");
    for (stage, seconds) in rows {
        let _ = writeln!(
            out,
            "| {stage} | {seconds:.1} | {:.2} | {:.2} |",
            seconds * 1e6 / vehicle_steps,
            seconds / plain
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing_of(pairs: &[(&str, f64)]) -> BTreeMap<String, f64> {
        pairs.iter().map(|&(k, v)| (k.to_owned(), v)).collect()
    }

    #[test]
    fn stages_are_given_per_vehicle_step_and_against_plain_sumo() {
        let timing = timing_of(&[
            ("plain_sumo_wall_s", 2.0),
            ("sumo_step_s", 3.0),
            ("state_read_s", 1.0),
            ("extraction_s", 2.0),
            ("prediction_s.sgn", 4.0),
            ("wall_s", 12.0),
            ("vehicle_steps", 1e6),
            ("steps", 1000.0),
            ("batch_frames.1", 30.0),
            ("batch_frames.17-64", 10.0),
            ("batch_frames.2-4", 60.0),
        ]);
        let t = table(&timing);
        assert!(
            t.contains("| harness alone (step + read + extraction) | 6.0 | 6.00 | 3.00 |"),
            "{t}"
        );
        assert!(t.contains("| predictor `sgn` | 4.0 | 4.00 | 2.00 |"), "{t}");
        // Bins in size order: 1, 2-4, 17-64.
        let order: Vec<usize> = ["| 1 |", "| 2-4 |", "| 17-64 |"]
            .iter()
            .filter_map(|b| t.find(b))
            .collect();
        assert_eq!(order.len(), 3);
        assert!(order.windows(2).all(|w| w[0] < w[1]), "{t}");
        assert!(t.contains("| 2-4 | 60 | 60.0 % |"), "{t}");
        assert!(!t.contains("without predictors"), "{t}");
    }

    #[test]
    fn every_stage_is_named_and_what_is_left_of_the_wall_is_shown() {
        let timing = timing_of(&[
            ("plain_sumo_wall_s", 2.0),
            ("setup_s", 0.5),
            ("sumo_start_s", 0.25),
            ("sumo_step_s", 3.0),
            ("state_read_s", 1.0),
            ("bridge_other_s", 0.25),
            ("extraction_s", 2.0),
            ("input_sampling_s", 0.25),
            ("graph_building_s", 0.5),
            ("prediction_s.sgn", 4.0),
            ("prediction_s.cv", 0.5),
            ("prediction_store_s", 0.25),
            ("scoring_s", 0.5),
            ("keeping_s", 0.25),
            ("sumo_close_s", 0.25),
            // The lump of the itemised stages is not counted again.
            ("prediction_and_scoring_s", 6.5),
            ("wall_s", 14.0),
            ("vehicle_steps", 1e6),
        ]);
        let t = table(&timing);
        // 0.5 + 0.25 + 3 + 1 + 0.25 + 2 + 0.25 + 0.5 + 4.5 + 0.25 + 0.5 + 0.25 + 0.25 = 13.5
        assert!(t.contains("| named stages, summed | 13.5 |"), "{t}");
        assert!(
            t.contains("| unattributed (wall − named stages) | 0.5 | 0.50 | 0.25 |"),
            "{t}"
        );
        assert!(!t.contains("prediction and scoring"), "{t}");
        let at = |row: &str| t.find(row).unwrap_or_else(|| panic!("no {row}: {t}"));
        assert!(at("building the predictors' graphs") < at("predictor `cv`"));
        assert!(at("predictor `sgn`") < at("storing predictions"));
        assert!(at("closing SUMO") < at("named stages"));
    }

    #[test]
    fn the_runs_without_predictors_get_a_table_of_their_own() {
        let timing = timing_of(&[
            ("plain_sumo_wall_s", 2.0),
            ("vehicle_steps", 1e6),
            ("no_predictors.runs", 3.0),
            ("no_predictors.plain_sumo_wall_s", 1.0),
            ("no_predictors.sumo_step_s", 1.0),
            ("no_predictors.state_read_s", 0.25),
            ("no_predictors.extraction_s", 0.25),
            ("no_predictors.wall_s", 2.5),
            ("no_predictors.vehicle_steps", 5e5),
        ]);
        let t = table(&timing);
        assert!(t.contains("in the 3 runs without predictors"), "{t}");
        let alone = t.split("without predictors").nth(1).unwrap_or_default();
        assert!(
            alone.contains("| harness alone (step + read + extraction) | 1.5 | 3.00 | 1.50 |"),
            "{t}"
        );
        assert!(
            alone.contains("| in-the-loop wall | 2.5 | 5.00 | 2.50 |"),
            "{t}"
        );
    }
}
