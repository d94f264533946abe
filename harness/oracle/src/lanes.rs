//! What the oracle learns of SUMO's lanes — links and lengths, each asked once — and the
//! chains of lanes a vehicle drives through in one step, rebuilt from those links.

use std::collections::{HashMap, HashSet, VecDeque};

use sim_api::{LaneId, SimQueries};

use crate::names::{Name, Names};

/// A chain holds at most this many lanes: one step (0.1 s) never spans more than the lane
/// it starts on, a junction's internal lanes (at most three in SUMO's nets) and the exit.
const MAX_CHAIN_LANES: usize = 6;

/// Index of a chain in [`LaneBook::chains`].
pub(crate) type ChainId = u32;

/// Lanes driven in order, with the start of each measured from the start of the first.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Chain {
    pub(crate) lanes: Vec<Name>,
    pub(crate) starts: Vec<f64>,
    /// The chain ends on a neighbour of the lane the vehicle is on: it left the junction
    /// on its link's lane and SUMO changed its lane in the same step.
    pub(crate) beside: bool,
}

impl Chain {
    /// s on the chain of `pos` on the chain's last lane.
    pub(crate) fn end_s(&self, pos: f64) -> f64 {
        self.starts.last().copied().unwrap_or(0.0) + pos
    }
}

#[derive(Debug, Default)]
pub(crate) struct LaneBook {
    /// Per lane, the lanes its links lead onto next (the first internal lane, else the
    /// link's target).
    next: HashMap<Name, Vec<Name>>,
    lengths: HashMap<Name, f64>,
    routes: HashMap<(Name, Name), Option<ChainId>>,
    /// (lane, internal lane ahead in the same junction) → distance to its start.
    approaches: HashMap<(Name, Name), Option<f64>>,
    /// Lane → the junction ahead (its own, for an internal lane) and the longest way
    /// through that junction's internal lanes after the lane.
    reaches: HashMap<Name, Option<(String, f64)>>,
    pub(crate) chains: Vec<Chain>,
}

/// Internal lanes (inside a junction) have ids starting with ':'.
pub(crate) fn is_internal(lane: &str) -> bool {
    lane.starts_with(':')
}

/// The edge of a lane: its id without the `_<index>` suffix.
pub(crate) fn edge_of(lane: &str) -> &str {
    match lane.rsplit_once('_') {
        Some((edge, index)) if !index.is_empty() && index.bytes().all(|b| b.is_ascii_digit()) => {
            edge
        }
        _ => lane,
    }
}

/// The junction of an internal lane: its id is `:<junction>_<link>_<lane>`.
pub(crate) fn junction_of(internal_lane: &str) -> Option<&str> {
    let rest = internal_lane.strip_prefix(':')?;
    let (edge, _) = rest.rsplit_once('_')?;
    Some(edge.rsplit_once('_')?.0)
}

/// A lane change: two different lanes of one normal edge.
pub(crate) fn is_lane_change(from: &str, to: &str) -> bool {
    from != to && !is_internal(from) && !is_internal(to) && edge_of(from) == edge_of(to)
}

impl LaneBook {
    pub(crate) fn length<Q: SimQueries>(
        &mut self,
        sim: &Q,
        names: &Names,
        lane: Name,
    ) -> Result<f64, Q::Error> {
        if let Some(&l) = self.lengths.get(&lane) {
            return Ok(l);
        }
        let l = sim.lane_length(&LaneId::new(names.name(lane)))?;
        self.lengths.insert(lane, l);
        Ok(l)
    }

    fn next_lanes<Q: SimQueries>(
        &mut self,
        sim: &Q,
        names: &mut Names,
        lane: Name,
    ) -> Result<Vec<Name>, Q::Error> {
        if let Some(next) = self.next.get(&lane) {
            return Ok(next.clone());
        }
        let links = sim.lane_links(&LaneId::new(names.name(lane)))?;
        let next: Vec<Name> = links
            .iter()
            .map(|l| names.intern(l.next_lane().as_str()))
            .collect();
        self.next.insert(lane, next.clone());
        Ok(next)
    }

    /// The chain a vehicle drove in one step from `from` to `to` (cached; the lane alone
    /// when they are the same). The shortest
    /// way along SUMO's links; failing that, a way through a junction that ends beside
    /// `to` on its edge (SUMO changed the vehicle's lane as it left the junction).
    pub(crate) fn chain<Q: SimQueries>(
        &mut self,
        sim: &Q,
        names: &mut Names,
        from: Name,
        to: Name,
    ) -> Result<Option<ChainId>, Q::Error> {
        if let Some(&known) = self.routes.get(&(from, to)) {
            return Ok(known);
        }
        if from == to {
            let id = self.store(sim, names, vec![from], false)?;
            self.routes.insert((from, to), Some(id));
            return Ok(Some(id));
        }
        let found = match self.search(sim, names, from, |l, _| l == to, |_, _| true)? {
            Some(lanes) => Some((lanes, false)),
            None if !is_internal(names.name(to)) => {
                let edge = edge_of(names.name(to)).to_owned();
                self.search(
                    sim,
                    names,
                    from,
                    |l, n| !is_internal(n.name(l)) && edge_of(n.name(l)) == edge,
                    |_, _| true,
                )?
                .filter(|lanes| lanes.len() >= 2 && is_internal(names.name(lanes[lanes.len() - 2])))
                .map(|lanes| (lanes, true))
            }
            None => None,
        };
        let id = match found {
            Some((lanes, beside)) => Some(self.store(sim, names, lanes, beside)?),
            None => None,
        };
        self.routes.insert((from, to), id);
        Ok(id)
    }

    fn store<Q: SimQueries>(
        &mut self,
        sim: &Q,
        names: &Names,
        lanes: Vec<Name>,
        beside: bool,
    ) -> Result<ChainId, Q::Error> {
        let mut starts = Vec::with_capacity(lanes.len());
        let mut s = 0.0;
        for &lane in &lanes {
            starts.push(s);
            s += self.length(sim, names, lane)?;
        }
        self.chains.push(Chain {
            lanes,
            starts,
            beside,
        });
        Ok(ChainId::try_from(self.chains.len() - 1).unwrap_or(ChainId::MAX))
    }

    /// How far ahead of the start of `from` the internal lane `to` starts, when `to` lies
    /// in the junction that `from` leads into (or `from` is an earlier internal lane of
    /// the same link): there the way is unique, so the distance is the vehicle's own.
    pub(crate) fn approach<Q: SimQueries>(
        &mut self,
        sim: &Q,
        names: &mut Names,
        from: Name,
        to: Name,
    ) -> Result<Option<f64>, Q::Error> {
        if from == to {
            return Ok(Some(0.0));
        }
        if let Some(&known) = self.approaches.get(&(from, to)) {
            return Ok(known);
        }
        let lanes = self.search(
            sim,
            names,
            from,
            |l, _| l == to,
            |l, n| l == from || is_internal(n.name(l)),
        )?;
        let mut offset = None;
        if let Some(lanes) = lanes {
            let mut s = 0.0;
            for &lane in &lanes[..lanes.len() - 1] {
                s += self.length(sim, names, lane)?;
            }
            offset = Some(s);
        }
        self.approaches.insert((from, to), offset);
        Ok(offset)
    }

    /// The junction a vehicle on `lane` is in or drives into next, and the longest way
    /// through that junction's internal lanes still ahead after `lane` (cached). `None`
    /// when no internal lane follows (a dead end).
    pub(crate) fn reach<Q: SimQueries>(
        &mut self,
        sim: &Q,
        names: &mut Names,
        lane: Name,
    ) -> Result<Option<(String, f64)>, Q::Error> {
        if let Some(known) = self.reaches.get(&lane) {
            return Ok(known.clone());
        }
        let junction = if is_internal(names.name(lane)) {
            junction_of(names.name(lane)).map(str::to_owned)
        } else {
            let next = self.next_lanes(sim, names, lane)?;
            next.iter()
                .find_map(|&l| junction_of(names.name(l)))
                .map(str::to_owned)
        };
        let found = match junction {
            Some(j) => Some((j, self.internal_rest(sim, names, lane, MAX_CHAIN_LANES)?)),
            None => None,
        };
        self.reaches.insert(lane, found.clone());
        Ok(found)
    }

    /// The longest chain of internal lanes that follows `lane`, m.
    fn internal_rest<Q: SimQueries>(
        &mut self,
        sim: &Q,
        names: &mut Names,
        lane: Name,
        depth: usize,
    ) -> Result<f64, Q::Error> {
        let mut longest: f64 = 0.0;
        if depth == 0 {
            return Ok(longest);
        }
        for next in self.next_lanes(sim, names, lane)? {
            if is_internal(names.name(next)) {
                let here = self.length(sim, names, next)?;
                let after = self.internal_rest(sim, names, next, depth - 1)?;
                longest = longest.max(here + after);
            }
        }
        Ok(longest)
    }

    /// Breadth-first along links from `from` to the first lane that `is_goal`, at most
    /// [`MAX_CHAIN_LANES`] lanes long, going on only from lanes that `through` allows.
    fn search<Q: SimQueries>(
        &mut self,
        sim: &Q,
        names: &mut Names,
        from: Name,
        is_goal: impl Fn(Name, &Names) -> bool,
        through: impl Fn(Name, &Names) -> bool,
    ) -> Result<Option<Vec<Name>>, Q::Error> {
        let mut queue: VecDeque<Vec<Name>> = VecDeque::from([vec![from]]);
        let mut seen: HashSet<Name> = HashSet::from([from]);
        while let Some(path) = queue.pop_front() {
            let Some(&last) = path.last() else { continue };
            if path.len() > 1 && is_goal(last, names) {
                return Ok(Some(path));
            }
            if path.len() >= MAX_CHAIN_LANES || !through(last, names) {
                continue;
            }
            for next in self.next_lanes(sim, names, last)? {
                if seen.insert(next) {
                    let mut longer = path.clone();
                    longer.push(next);
                    queue.push_back(longer);
                }
            }
        }
        Ok(None)
    }
}
