//! What `diabench train --variant` names, trained: SGN or an ablation, the `mlp3`
//! baseline, or the position prior (counted, not trained), and what a trained model
//! leaves beside its weights — its loss curves as CSV, SVG and PNG.

use std::path::Path;

use burn::prelude::Device;

use crate::training::{
    EpochStats, Example, ModelCard, Progress, TrainError, TrainOptions, Trained, TrainedMlp3,
};
use crate::{SgnConfig, Variant};

/// A `--variant`: `full` (SGN), `nc`, `ua` (the ablations of §IX; also as `sgn`,
/// `sgn-nc`, `sgn-ua`), `mlp3` or `prior`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Learner {
    Sgn(Variant),
    Mlp3,
    Prior,
}

/// A `--variant` name that is none of them.
#[derive(Debug, thiserror::Error)]
#[error("unknown variant `{0}` (full, nc or ua)")]
pub struct UnknownVariant(pub String);

impl std::str::FromStr for Learner {
    type Err = UnknownVariant;

    fn from_str(name: &str) -> Result<Self, Self::Err> {
        Ok(match name {
            "mlp3" => Self::Mlp3,
            "prior" => Self::Prior,
            "full" | "sgn" => Self::Sgn(Variant::Full),
            "nc" | "sgn-nc" => Self::Sgn(Variant::NoConcat),
            "ua" | "sgn-ua" => Self::Sgn(Variant::UniformAttention),
            other => return Err(UnknownVariant(other.to_owned())),
        })
    }
}

/// A trained model of either learner.
pub enum Model {
    Sgn(Box<Trained>),
    Mlp3(Box<TrainedMlp3>),
}

/// The weights have no useful `Debug`; the variant and its best epoch say which it is.
impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let kind = match self {
            Model::Sgn(_) => "Sgn",
            Model::Mlp3(_) => "Mlp3",
        };
        f.debug_struct("Model")
            .field("kind", &kind)
            .field("best_epoch", &self.card().best_epoch)
            .finish_non_exhaustive()
    }
}

impl Model {
    pub fn card(&self) -> &ModelCard {
        match self {
            Model::Sgn(t) => &t.card,
            Model::Mlp3(t) => &t.card,
        }
    }

    /// The card, to record provenance in before saving.
    pub fn card_mut(&mut self) -> &mut ModelCard {
        match self {
            Model::Sgn(t) => &mut t.card,
            Model::Mlp3(t) => &mut t.card,
        }
    }

    /// config.json and model.bpk into `dir`.
    pub fn save(&self, dir: &Path) -> Result<(), TrainError> {
        match self {
            Model::Sgn(t) => crate::training::save(t, dir),
            Model::Mlp3(t) => crate::training::save_mlp3(t, dir),
        }
    }
}

/// Trains `learner` on `examples`. For `mlp3`, also how many examples were left out
/// (the true DIA is not among the three nearest). The prior is counted, not trained
/// (`crate::prior::PositionPrior::fit`), and is refused here.
pub fn train(
    learner: Learner,
    examples: &[Example],
    options: &TrainOptions,
    device: &Device,
    on_progress: impl FnMut(Progress<'_>),
) -> Result<(Model, Option<usize>), TrainError> {
    Ok(match learner {
        Learner::Sgn(variant) => {
            let config = SgnConfig::new(variant);
            let t = crate::training::train(examples, &config, options, device, on_progress)?;
            (Model::Sgn(Box::new(t)), None)
        }
        Learner::Prior => {
            return Err(TrainError::BadOption {
                name: "variant",
                value: "prior".into(),
                why: "the position prior is counted (sgn::prior), not trained",
            });
        }
        Learner::Mlp3 => {
            // mlp3 shares the full SGN's sizes (features, heads).
            let config = SgnConfig::new(Variant::Full);
            let (t, left_out) =
                crate::training::train_mlp3(examples, &config, options, device, on_progress)?;
            (Model::Mlp3(Box::new(t)), Some(left_out))
        }
    })
}

/// The loss curves of a training run, as the files `train` writes beside the model.
#[derive(Debug, Clone)]
pub struct LossCurves {
    /// loss.csv: one row per epoch.
    pub csv: String,
    /// loss.svg: train loss and validation NLL against epoch.
    pub svg: String,
    /// loss.png: the same chart (axes, ticks and legend in plot's pixel font).
    pub png: Vec<u8>,
}

impl LossCurves {
    pub fn of(epochs: &[EpochStats]) -> Result<Self, TrainError> {
        let mut csv = String::from("epoch,train_loss,val_nll,val_ce,val_accuracy\n");
        for s in epochs {
            csv.push_str(&format!(
                "{},{},{},{},{}\n",
                s.epoch, s.train_loss, s.val_nll, s.val_ce, s.val_accuracy
            ));
        }
        let series = loss_series(epochs);
        let last = epochs.len().max(1).to_string();
        let svg = plot::Chart::fitting(640.0, 360.0, 48.0, &series).line_chart_svg(
            LOSS_LABELS,
            &series,
            ("1", &last),
        );
        let png = plot::Chart::fitting(640.0, 360.0, 56.0, &series)
            .line_chart_png(LOSS_LABELS, &series, ("1", &last))
            .map_err(|e| TrainError::Io {
                path: "loss.png".into(),
                message: e.to_string(),
            })?;
        Ok(Self { csv, svg, png })
    }
}

const LOSS_LABELS: plot::Labels<'static> = plot::Labels {
    title: "training loss",
    x: "epoch",
    y: "loss",
};

/// The loss curves (train loss, validation NLL) against epoch, on one shared scale.
fn loss_series(epochs: &[EpochStats]) -> [plot::Series; 2] {
    let n = (epochs.len().max(2) - 1) as f64;
    let line = |name: &str, colour, value: fn(&EpochStats) -> f64| plot::Series {
        name: name.to_owned(),
        colour,
        points: epochs
            .iter()
            .enumerate()
            .map(|(k, e)| (k as f64 / n, value(e)))
            .collect(),
    };
    [
        line("train loss", [0x4e, 0x79, 0xa7], |e| e.train_loss),
        line("val NLL", [0xe1, 0x57, 0x59], |e| e.val_nll),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variant_names_parse_as_the_cli_took_them() {
        for (name, learner) in [
            ("full", Learner::Sgn(Variant::Full)),
            ("sgn-nc", Learner::Sgn(Variant::NoConcat)),
            ("ua", Learner::Sgn(Variant::UniformAttention)),
            ("mlp3", Learner::Mlp3),
            ("prior", Learner::Prior),
        ] {
            assert_eq!(name.parse::<Learner>().expect(name), learner);
        }
        let e = "sgm".parse::<Learner>().expect_err("unknown").to_string();
        assert_eq!(e, "unknown variant `sgm` (full, nc or ua)");
    }
}
