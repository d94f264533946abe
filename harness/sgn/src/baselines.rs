//! Non-learned baselines: `cv` (constant-velocity gap arrival) and `nearest` (the gap
//! nearest the active point). Both read only the current step of the Table I features.

use predict_api::{InputShape, PredictError, ShapeError, check_graphs};

use crate::predictor::{Gaussian3, Graph, Prediction, Predictor, feature as f};

/// The assumed ego length for y_s2, m.
const EGO_LENGTH: f64 = 5.0;

/// The ego's distance to the active point and its speed, read from the reference DIA
/// (whose rear boundary is the ego's front bumper).
fn ego(graph: &Graph) -> Result<(f64, f64), ShapeError> {
    let r = graph.current(0)?;
    Ok((-f64::from(r[f::D_LON_R]), f64::from(r[f::V_R])))
}

fn arrival_time(distance: f64, speed: f64) -> f64 {
    if distance <= 0.0 {
        0.0
    } else {
        distance / speed.max(0.5)
    }
}

/// A single wide Gaussian per node around the constant-velocity guess.
fn mixtures(graph: &Graph) -> Result<Vec<Vec<Gaussian3>>, ShapeError> {
    let (d_e, v_e) = ego(graph)?;
    let t = arrival_time(d_e, v_e);
    (0..graph.nodes)
        .map(|j| {
            let node = graph.current(j)?;
            let rear_at_t = f64::from(node[f::D_LON_R]) + f64::from(node[f::V_R]) * t;
            let s2 = if j == 0 { 0.0 } else { -EGO_LENGTH - rear_at_t };
            let var = [
                (2.0f64).max(0.2 * d_e.abs()).powi(2),
                10.0f64.powi(2),
                (0.5f64).max(0.3 * t).powi(2),
            ];
            Ok(vec![Gaussian3 {
                weight: 1.0,
                mean: [d_e.max(0.0), s2, t],
                cov: [[var[0], 0.0, 0.0], [0.0, var[1], 0.0], [0.0, 0.0, var[2]]],
            }])
        })
        .collect()
}

/// Predicts with a rule that picks one node per graph (the rule reads the current step of
/// Table I features, so every graph is checked for them first).
fn predict_by(
    graphs: &[Graph],
    choose: impl Fn(&Graph) -> Result<usize, ShapeError>,
) -> Result<Vec<Prediction>, PredictError> {
    check_graphs(graphs, InputShape::TABLE_ONE)?;
    let one = |g: &Graph| -> Result<Prediction, ShapeError> {
        Ok(Prediction {
            probs: soft_choice(g.nodes, choose(g)?, 0.8),
            mixtures: mixtures(g)?,
        })
    };
    graphs
        .iter()
        .map(|g| one(g).map_err(|e| PredictError::new(e.to_string())))
        .collect()
}

/// The node with the smallest score (ties: the lower index); node 0 when none qualifies.
fn argmin(
    candidates: impl Iterator<Item = Result<Option<(usize, f64)>, ShapeError>>,
) -> Result<usize, ShapeError> {
    let scored: Vec<(usize, f64)> = candidates
        .filter_map(Result::transpose)
        .collect::<Result<_, _>>()?;
    Ok(scored
        .into_iter()
        .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
        .map_or(0, |(j, _)| j))
}

/// Puts `p` on the chosen node and spreads the rest evenly (finite NLL for the others).
fn soft_choice(nodes: usize, chosen: usize, p: f64) -> Vec<f64> {
    if nodes <= 1 {
        return vec![1.0; nodes];
    }
    let rest = (1.0 - p) / (nodes - 1) as f64;
    (0..nodes)
        .map(|j| if j == chosen { p } else { rest })
        .collect()
}

/// The gap the ego reaches first if everyone keeps their speed: the one that contains the
/// active point when the ego arrives there; else the ego's own front gap.
#[derive(Debug, Default)]
pub struct ConstantVelocity;

impl Predictor for ConstantVelocity {
    fn name(&self) -> &str {
        "cv"
    }

    fn predict(&self, graphs: &[Graph]) -> Result<Vec<Prediction>, PredictError> {
        predict_by(graphs, |g| {
            let (d_e, v_e) = ego(g)?;
            let t = arrival_time(d_e, v_e);
            argmin((1..g.nodes).map(|j| {
                let n = g.current(j)?;
                let rear = f64::from(n[f::D_LON_R]) + f64::from(n[f::V_R]) * t;
                let front = f64::from(n[f::D_LON_F]) + f64::from(n[f::V_F]) * t;
                Ok((rear <= 0.0 && front >= 0.0).then_some((j, (rear + front).abs())))
            }))
        })
    }
}

/// How far node `j`'s centre is from the active point now, m.
pub(crate) fn centre_distance(graph: &Graph, j: usize) -> Result<f64, ShapeError> {
    let n = graph.current(j)?;
    Ok((0.5 * (f64::from(n[f::D_LON_F]) + f64::from(n[f::D_LON_R]))).abs())
}

/// The gap whose centre is nearest the active point now.
#[derive(Debug, Default)]
pub struct NearestGap;

impl Predictor for NearestGap {
    fn name(&self) -> &str {
        "nearest"
    }

    fn predict(&self, graphs: &[Graph]) -> Result<Vec<Prediction>, PredictError> {
        predict_by(graphs, |g| {
            argmin((1..g.nodes).map(|j| Ok(Some((j, centre_distance(g, j)?)))))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference DIA: ego 20 m before the point at 10 m/s. Node 1: a gap whose rear is 30 m
    /// before the point at 10 m/s (it reaches the point in 3 s, after the ego's 2 s).
    /// Node 2: a gap that has passed (rear 5 m beyond).
    fn graph() -> Graph {
        let mut features = vec![0f32; 3 * 10];
        let set =
            |features: &mut Vec<f32>, node: usize, k: usize, v: f32| features[node * 10 + k] = v;
        set(&mut features, 0, f::D_LON_R, -20.0);
        set(&mut features, 0, f::V_R, 10.0);
        set(&mut features, 0, f::D_LON_F, 60.0);
        set(&mut features, 1, f::D_LON_F, 80.0);
        set(&mut features, 1, f::V_F, 10.0);
        set(&mut features, 1, f::D_LON_R, -30.0);
        set(&mut features, 1, f::V_R, 10.0);
        set(&mut features, 2, f::D_LON_F, 40.0);
        set(&mut features, 2, f::D_LON_R, 5.0);
        Graph {
            nodes: 3,
            history: 1,
            features_per_step: 10,
            features,
        }
    }

    fn assert_close(got: &[f64], want: &[f64]) {
        assert_eq!(got.len(), want.len());
        assert!(
            got.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12),
            "{got:?} vs {want:?}"
        );
    }

    #[test]
    fn cv_picks_the_gap_that_holds_the_point_when_the_ego_arrives() {
        let p = &ConstantVelocity.predict(&[graph()]).expect("predicts")[0];
        assert_close(&p.probs, &[0.1, 0.8, 0.1]);
        assert!((p.probs.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(
            (p.mixtures[1][0].mean[2] - 2.0).abs() < 1e-12,
            "arrival in 2 s"
        );
        assert!(
            (p.mixtures[1][0].mean[0] - 20.0).abs() < 1e-12,
            "20 m to travel"
        );
    }

    #[test]
    fn nearest_picks_the_gap_centred_nearest_the_point() {
        let p = &NearestGap.predict(&[graph()]).expect("predicts")[0];
        // Centres: node 1 at 25 m, node 2 at 22.5 m.
        assert_close(&p.probs, &[0.1, 0.1, 0.8]);
    }

    #[test]
    fn a_graph_without_table_one_features_is_an_error_not_a_panic() {
        let mut narrow = graph();
        narrow.features_per_step = 4;
        narrow.features.truncate(12);
        for p in [&ConstantVelocity as &dyn Predictor, &NearestGap] {
            let e = p.predict(&[graph(), narrow.clone()]).expect_err("refused");
            assert_eq!(e.message, "graph 1: expected 10 features per step, got 4");
        }
        let mut short = graph();
        short.features.pop();
        assert!(ConstantVelocity.predict(&[short]).is_err());
    }
}
