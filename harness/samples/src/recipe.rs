//! The training recipe: which examples a model trains on and how it is optimised —
//! every setting and its default in one place, here in the crate of training data so
//! that the suite's `[training]` (scenario-gen) and the model (sgn) share it without the
//! generator depending on the model.

/// A training recipe: which examples a model trains on and how it is optimised — every
/// setting and its default in one place. `diabench train`'s flags default to
/// [`Recipe::PAPER`] (`Recipe::default()`), a suite's `[training]` to
/// [`Recipe::SHIPPED`], and `sgn::training::TrainOptions::default` is the paper's optimisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recipe {
    pub seed: u64,
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    /// β in L = L_regress + β·L_class (eq. 16).
    pub beta: f64,
    /// Epochs without validation improvement before stopping.
    pub patience: usize,
    /// Share of scenario runs held out for validation.
    pub validation_fraction: f64,
    /// Train on interactive frames only (two or more candidate DIAs).
    pub interactive_only: bool,
    /// Keep every k-th frame of each run (consecutive 0.1 s frames are nearly identical).
    pub stride: usize,
    /// At most this many examples after the two above, thinned evenly; 0: no limit.
    pub max_samples: usize,
}

impl Recipe {
    /// The paper's recipe (§VI: Adam, learning rate 1e-3, batches of 512), 30 epochs
    /// with early stopping after 5 without improvement, every frame: `diabench train`'s
    /// defaults.
    pub const PAPER: Self = Self {
        seed: 0,
        epochs: 30,
        batch_size: 512,
        learning_rate: 1e-3,
        beta: 1.0,
        patience: 5,
        validation_fraction: 0.2,
        interactive_only: false,
        stride: 1,
        max_samples: 0,
    };

    /// What the shipped models were trained with (models/sgn-roundabout/config.json's
    /// command: interactive frames, every 4th, 80 epochs, patience 6, seed 1), and the
    /// cap of 18 000 samples `bench` puts on the models it trains (so in-domain models see
    /// about as much data as the zero-shot one): a suite's `[training]` defaults.
    pub const SHIPPED: Self = Self {
        seed: 1,
        epochs: 80,
        patience: 6,
        interactive_only: true,
        stride: 4,
        max_samples: 18_000,
        ..Self::PAPER
    };
}

impl Default for Recipe {
    fn default() -> Self {
        Self::PAPER
    }
}
