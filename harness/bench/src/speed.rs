//! The speed table of a report (`diabench speed`, `make bench-speed`): where the
//! in-the-loop time goes, per stage in seconds, in µs per vehicle-step, and as a ratio to
//! the plain `sumo` binary simulating the same scenes — the figures the speed targets
//! are stated in — and the distribution of per-step batch sizes.

use std::collections::BTreeMap;
use std::fmt::Write;

/// The table for a report's `timing` (summed over its test runs).
pub fn table(timing: &BTreeMap<String, f64>) -> String {
    let get = |k: &str| timing.get(k).copied().unwrap_or(f64::NAN);
    let vehicle_steps = get("vehicle_steps");
    let plain = get("plain_sumo_wall_s");
    let harness = get("sumo_step_s") + get("state_read_s") + get("extraction_s");
    let mut rows: Vec<(String, f64)> = vec![
        ("plain `sumo` binary, same scenes and time".into(), plain),
        ("libsumo step (in the loop)".into(), get("sumo_step_s")),
        ("state read through the bridge".into(), get("state_read_s")),
        ("extraction (and labelling)".into(), get("extraction_s")),
        ("harness alone (step + read + extraction)".into(), harness),
    ];
    rows.extend(timing.iter().filter_map(|(k, v)| {
        Some((
            format!("predictor `{}`", k.strip_prefix("prediction_s.")?),
            *v,
        ))
    }));
    rows.push(("in-the-loop wall".into(), get("wall_s")));
    let mut out = String::new();
    stage_table(&rows, vehicle_steps, plain, &mut out);
    let _ = writeln!(
        out,
        "\n{vehicle_steps:.0} vehicle-steps over {:.0} steps.",
        get("steps")
    );
    no_predictor_table(timing, &mut out);
    let bins: Vec<(&String, &f64)> = timing
        .iter()
        .filter(|(k, _)| k.starts_with("batch_frames."))
        .collect();
    if !bins.is_empty() {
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
    out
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
    let harness = get("sumo_step_s") + get("state_read_s") + get("extraction_s");
    let rows = [
        ("plain `sumo` binary, same scenes and time", plain),
        ("libsumo step (in the loop)", get("sumo_step_s")),
        ("state read through the bridge", get("state_read_s")),
        ("extraction (and labelling)", get("extraction_s")),
        ("harness alone (step + read + extraction)", harness),
        ("in-the-loop wall", get("wall_s")),
    ]
    .map(|(stage, seconds)| (stage.to_owned(), seconds));
    stage_table(&rows, vehicle_steps, plain, out);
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
