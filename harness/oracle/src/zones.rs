//! SUMO's conflict-zone centres, learned from `getJunctionFoes` answers.
//!
//! An answer gives, for the ego and the foe, the distance from the front bumper to the
//! zone's entry and exit along its route, and the internal lane on which the zone lies.
//! While a vehicle is on that lane, its lane position plus the mean of the two distances
//! is the zone centre as a position on the lane; it does not move, so one reading per
//! ordered lane pair suffices. Every further reading is kept as a spread, which shows
//! whether that reasoning holds (notes §2.5: it does to 1e-14 m).

use std::collections::HashMap;

use serde::Serialize;

use crate::names::Name;

/// A zone centre on `lane` for the conflict with `foe_lane`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub(crate) struct Centre {
    /// Position on the lane, SUMO length units.
    pub(crate) at: f64,
    pub(crate) readings: u64,
    /// Largest distance of a later reading from the first, m.
    pub(crate) spread: f64,
}

#[derive(Debug, Default)]
pub(crate) struct ZoneBook {
    /// (lane, foe lane) → the centre on `lane`.
    centres: HashMap<(Name, Name), Centre>,
}

impl ZoneBook {
    pub(crate) fn learn(&mut self, lane: Name, foe_lane: Name, at: f64) {
        if !at.is_finite() {
            return;
        }
        self.centres
            .entry((lane, foe_lane))
            .and_modify(|c| {
                c.readings += 1;
                c.spread = c.spread.max((at - c.at).abs());
            })
            .or_insert(Centre {
                at,
                readings: 1,
                spread: 0.0,
            });
    }

    pub(crate) fn get(&self, lane: Name, foe_lane: Name) -> Option<&Centre> {
        self.centres.get(&(lane, foe_lane))
    }

    pub(crate) fn contains(&self, lane: Name, foe_lane: Name) -> bool {
        self.centres.contains_key(&(lane, foe_lane))
    }

    pub(crate) fn len(&self) -> usize {
        self.centres.len()
    }

    pub(crate) fn max_spread(&self) -> f64 {
        self.centres.values().map(|c| c.spread).fold(0.0, f64::max)
    }

    /// Every centre on each lane: lane → [(foe lane, position)].
    pub(crate) fn by_lane(&self) -> HashMap<Name, Vec<(Name, f64)>> {
        let mut out: HashMap<Name, Vec<(Name, f64)>> = HashMap::new();
        for (&(lane, foe), c) in &self.centres {
            out.entry(lane).or_default().push((foe, c.at));
        }
        out
    }
}
