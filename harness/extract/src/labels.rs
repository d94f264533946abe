//! The streaming event detector: passages at topological points, insertion events, and
//! labels for the buffered frames (DESIGN.md, "Insertion event" and "Labels").

use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;

use rustc_hash::FxHashMap as HashMap;
use scene::{PathId, PointId, PointKind};
use serde::Serialize;

use crate::config::ExtractConfig;
use crate::dia::{BoundaryKind, Dia, Relation};
use crate::frame::{ActiveKind, DropReason, Frame};
use crate::index::MapIndex;
use crate::world::{VehIx, World};

/// A front bumper crossing a topological point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Passage {
    pub vehicle: VehIx,
    pub point: PointId,
    pub path: PathId,
    /// Interpolated between the two steps around the crossing, s.
    pub time: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    Crossing,
    Merge,
    LaneChange,
    StopLine,
}

/// The ground truth for one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Label {
    /// Index of the inserted DIA among the frame's nodes.
    pub class: usize,
    /// Arc length the ego travels from the frame to the event, m.
    pub y_s1: f64,
    /// Distance from the inserted DIA's rear boundary to the ego's rear at the event, m
    /// (0 for the reference DIA, whose rear boundary is the ego; capped at the
    /// observation range for a virtual boundary).
    pub y_s2: f64,
    /// Time from the frame to the event, s.
    pub y_t: f64,
    pub event_kind: EventKind,
    pub event_time: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LabelledFrame {
    pub frame: Arc<Frame>,
    pub label: Label,
}

/// The inserted DIA as events.jsonl records it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DiaSummary {
    pub id: String,
    pub path: u32,
    pub front: String,
    pub rear: String,
    pub front_s: f64,
    pub rear_s: f64,
}

/// One insertion event (a line of events.jsonl).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InsertionEvent {
    pub vehicle: String,
    pub time: f64,
    pub kind: EventKind,
    pub point: Option<u32>,
    pub x: f64,
    pub y: f64,
    pub leader: Option<String>,
    pub follower: Option<String>,
    pub dia: Option<DiaSummary>,
    pub labelled_frames: usize,
    pub dropped_frames: usize,
}

#[derive(Debug)]
struct PendingEvent {
    vehicle: VehIx,
    point: PointId,
    time: f64,
    ego_path: PathId,
    /// Vehicles that passed the point before the ego, most recent first.
    before: Vec<VehIx>,
    follower: Option<VehIx>,
    /// Path of the first vehicle after the ego that came from another path.
    foe_follower_path: Option<PathId>,
    odometer: f64,
    length: f64,
    /// Distance to the point at the event time of every vehicle on a path through it.
    distances: HashMap<VehIx, f64>,
    frames: Vec<Arc<Frame>>,
}

/// A frame waiting for its label, with what the per-step checks read of it kept inline
/// (every step reads every buffered frame's active point: no pointer chase for that).
#[derive(Debug)]
struct Buffered {
    kind: ActiveKind,
    time: f64,
    frame: Arc<Frame>,
}

/// What one step produced.
#[derive(Debug, Default)]
pub struct StepOutput {
    /// This step's frames, to ask predictors about (before the outcome exists).
    pub frames: Vec<Arc<Frame>>,
    /// Earlier frames that an event of this step labelled.
    pub labelled: Vec<LabelledFrame>,
    /// Events resolved in this step.
    pub events: Vec<InsertionEvent>,
}

/// A lane change seen this step (the lane id switched to a neighbour lane), with the
/// vehicles around the ego on the target lane read along its route by the extractor.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneChange {
    pub vehicle: VehIx,
    pub target: crate::index::LaneIx,
    /// Vehicles ahead within the observation range, nearest first: the first is the new
    /// leader.
    pub ahead: Vec<VehIx>,
    /// The vehicle directly behind on the target lane (or upstream of it).
    pub follower: Option<VehIx>,
}

/// Passed-vehicle logs per point are trimmed to this many entries.
const LOG_KEEP: usize = 64;

#[derive(Debug)]
pub struct Detector {
    config: ExtractConfig,
    logs: HashMap<PointId, VecDeque<Passage>>,
    /// Per ego, its frames still waiting for a label, oldest first.
    buffers: HashMap<VehIx, VecDeque<Buffered>>,
    pending: Vec<PendingEvent>,
    dropped: BTreeMap<DropReason, u64>,
}

impl Detector {
    pub fn new(config: ExtractConfig) -> Self {
        Self {
            config,
            logs: HashMap::default(),
            buffers: HashMap::default(),
            pending: Vec::new(),
            dropped: BTreeMap::new(),
        }
    }

    pub fn dropped(&self) -> &BTreeMap<DropReason, u64> {
        &self.dropped
    }

    fn drop_frames(&mut self, reason: DropReason, n: usize) {
        if n > 0 {
            *self.dropped.entry(reason).or_default() += n as u64;
        }
    }

    /// Takes the vehicle's buffered frames whose active point matches.
    fn take_frames(&mut self, v: VehIx, matches: impl Fn(&ActiveKind) -> bool) -> Vec<Arc<Frame>> {
        self.take_frames_where(v, |f| matches(&f.active.kind))
    }

    fn take_frames_where(&mut self, v: VehIx, matches: impl Fn(&Frame) -> bool) -> Vec<Arc<Frame>> {
        let Some(buffer) = self.buffers.get_mut(&v) else {
            return Vec::new();
        };
        let (taken, kept): (Vec<_>, Vec<_>) = buffer.drain(..).partition(|b| matches(&b.frame));
        buffer.extend(kept);
        taken.into_iter().map(|b| b.frame).collect()
    }

    /// Logs this step's passages (in time order), sets followers of waiting events, and
    /// opens an event for every ego that passed a point its frames had as active.
    pub fn record_passages(
        &mut self,
        passages: &[Passage],
        world: &World,
        index: &MapIndex,
        occupancy: &[Vec<(f64, VehIx)>],
        out: &mut StepOutput,
    ) {
        let now = world.time;
        for p in passages {
            for pend in self
                .pending
                .iter_mut()
                .filter(|e| e.point == p.point && e.vehicle != p.vehicle && e.time <= p.time)
            {
                pend.follower.get_or_insert(p.vehicle);
                if p.path != pend.ego_path {
                    pend.foe_follower_path.get_or_insert(p.path);
                }
            }
            let log = self.logs.entry(p.point).or_default();
            let before: Vec<VehIx> = log.iter().rev().map(|x| x.vehicle).collect();
            log.push_back(*p);
            while log.len() > LOG_KEEP {
                log.pop_front();
            }
            let frames = self.take_frames(p.vehicle, |a| *a == ActiveKind::Topological(p.point));
            if frames.is_empty() {
                continue;
            }
            let ego = world.vehicle(p.vehicle);
            let mut distances = HashMap::default();
            for &(y, s_y) in &index.map.point(p.point).paths {
                for &(s, u) in &occupancy[y.0 as usize] {
                    distances
                        .entry(u)
                        .or_insert(s_y - s + world.vehicle(u).speed * (now - p.time));
                }
            }
            self.pending.push(PendingEvent {
                vehicle: p.vehicle,
                point: p.point,
                time: p.time,
                ego_path: p.path,
                before,
                follower: None,
                foe_follower_path: None,
                odometer: ego.odometer - ego.speed * (now - p.time),
                length: ego.length,
                distances,
                frames,
            });
        }
        self.resolve_ready(world, now, out);
    }

    /// Stage-one and lane-change events, buffering of this step's frames, expiry.
    pub fn after_frames(
        &mut self,
        frames: &[Arc<Frame>],
        lane_changes: &[LaneChange],
        world: &World,
        index: &MapIndex,
        arrived: &[sim_api::VehicleId],
        out: &mut StepOutput,
    ) {
        let now = world.time;
        let current: HashMap<VehIx, &Arc<Frame>> = frames.iter().map(|f| (f.vehicle, f)).collect();
        for &v in &world.present {
            let active_now = current.get(&v).map(|f| f.active.kind);
            // Stage one ends when the active point moves on (DESIGN.md, case 4 first stage):
            // the buffered frames' stop lines other than the one active now, in order.
            let mut ended: Vec<PointId> = self
                .buffers
                .get(&v)
                .map(|b| {
                    b.iter()
                        .filter_map(|f| match f.kind {
                            ActiveKind::Regulatory(p) => Some(p),
                            _ => None,
                        })
                        .filter(|p| active_now != Some(ActiveKind::Regulatory(*p)))
                        .collect()
                })
                .unwrap_or_default();
            ended.dedup();
            for point in ended {
                let taken = self.take_frames(v, |a| *a == ActiveKind::Regulatory(point));
                self.stop_line_event(v, point, taken, current.get(&v).copied(), world, index, out);
            }
        }
        for change in lane_changes {
            let prev = world.vehicle(change.vehicle).prev_lane;
            // Only frames taken on the lane it left had the target lane beside them.
            let taken = self.take_frames_where(change.vehicle, |f| {
                f.active.kind == ActiveKind::Default && f.lane == prev
            });
            self.lane_change_event(change, taken, world, index, out);
        }
        for frame in frames {
            self.buffers
                .entry(frame.vehicle)
                .or_default()
                .push_back(Buffered {
                    kind: frame.active.kind,
                    time: frame.time,
                    frame: Arc::clone(frame),
                });
        }
        for gone in arrived.iter().filter_map(|a| world.lookup(a.as_str())) {
            let n = self.buffers.remove(&gone).map_or(0, |b| b.len());
            self.drop_frames(DropReason::VehicleLeft, n);
        }
        let t_max = self.config.t_max;
        let mut expired = 0;
        for buffer in self.buffers.values_mut() {
            while buffer.front().is_some_and(|f| now - f.time > t_max) {
                buffer.pop_front();
                expired += 1;
            }
        }
        self.drop_frames(DropReason::NoEventWithinTMax, expired);
        self.resolve_ready(world, now, out);
    }

    pub fn finish(&mut self, world: &World, out: &mut StepOutput) {
        let n: usize = self.buffers.values().map(VecDeque::len).sum();
        self.buffers.clear();
        self.drop_frames(DropReason::RunEnded, n);
        // Resolution needs only the stored state, not the map.
        let pending = std::mem::take(&mut self.pending);
        for event in pending {
            self.resolve(event, world, out);
        }
    }

    /// Resolves the pending events that can be: a foe-path follower passed, or T_max
    /// went by without one.
    fn resolve_ready(&mut self, world: &World, now: f64, out: &mut StepOutput) {
        let t_max = self.config.t_max;
        let is_ready = |e: &PendingEvent| e.foe_follower_path.is_some() || now - e.time > t_max;
        if !self.pending.iter().any(is_ready) {
            return;
        }
        let (ready, waiting): (Vec<_>, Vec<_>) = std::mem::take(&mut self.pending)
            .into_iter()
            .partition(is_ready);
        self.pending = waiting;
        for event in ready {
            self.resolve(event, world, out);
        }
    }

    /// Labels an event's frames: the inserted DIA is the one whose front boundary is the
    /// leader (or the latest earlier passer still observed at the frame), else the first
    /// DIA of the path the first foe-path follower came from.
    fn resolve(&mut self, event: PendingEvent, world: &World, out: &mut StepOutput) {
        let range = self.config.observation_range;
        let kind = match world_point_kind(&event) {
            PointKind::Merge => EventKind::Merge,
            _ => EventKind::Crossing,
        };
        let mut labelled = 0;
        let mut dropped = 0;
        let mut last_dia: Option<&Dia> = None;
        let mut last_time = f64::NEG_INFINITY;
        for frame in &event.frames {
            let class = inserted_class(frame, &event.before, event.foe_follower_path);
            let Some(class) = class else {
                dropped += 1;
                continue;
            };
            let dia = &frame.dias[class];
            let y_s2 = if class == 0 {
                0.0
            } else {
                match dia.rear.kind {
                    BoundaryKind::Vehicle(q) => event
                        .distances
                        .get(&q)
                        .map_or(range, |d| (d - event.length).clamp(-range, range)),
                    _ => range,
                }
            };
            out.labelled.push(label_frame(
                frame,
                class,
                event.odometer,
                y_s2,
                kind,
                event.time,
            ));
            labelled += 1;
            if frame.time > last_time {
                last_time = frame.time;
                last_dia = Some(dia);
            }
        }
        self.drop_frames(DropReason::NoInsertedDia, dropped);
        let (x, y) = event
            .frames
            .first()
            .map_or((f64::NAN, f64::NAN), |f| (f.active.x, f.active.y));
        out.events.push(InsertionEvent {
            vehicle: world.name(event.vehicle).to_owned(),
            time: event.time,
            kind,
            point: Some(event.point.0),
            x,
            y,
            leader: event.before.first().map(|v| world.name(*v).to_owned()),
            follower: event.follower.map(|v| world.name(v).to_owned()),
            dia: last_dia.map(|d| summary(d, world)),
            labelled_frames: labelled,
            dropped_frames: dropped,
        });
    }

    #[allow(clippy::too_many_arguments)]
    fn stop_line_event(
        &mut self,
        v: VehIx,
        point: PointId,
        frames: Vec<Arc<Frame>>,
        current: Option<&Arc<Frame>>,
        world: &World,
        index: &MapIndex,
        out: &mut StepOutput,
    ) {
        if frames.is_empty() {
            return;
        }
        let now = world.time;
        let odometer = world.vehicle(v).odometer;
        for frame in &frames {
            out.labelled.push(label_frame(
                frame,
                0,
                odometer,
                0.0,
                EventKind::StopLine,
                now,
            ));
        }
        let rp = index.map.point(point);
        let leader = current.and_then(|f| match f.dias[0].front.kind {
            BoundaryKind::Vehicle(u) => Some(world.name(u).to_owned()),
            _ => None,
        });
        out.events.push(InsertionEvent {
            vehicle: world.name(v).to_owned(),
            time: now,
            kind: EventKind::StopLine,
            point: Some(point.0),
            x: rp.x,
            y: rp.y,
            leader,
            follower: None,
            dia: frames.last().map(|f| summary(&f.dias[0], world)),
            labelled_frames: frames.len(),
            dropped_frames: 0,
        });
    }

    /// A lane change onto `change.target` (at the step the lane id switches): the
    /// inserted DIA lies on the frame's DIAs of the path through the target lane, bounded
    /// in front by the new leader — the nearest vehicle ahead along the ego's route,
    /// across internal lanes into the next edges. When the leader bounds no DIA of an
    /// earlier frame (it was not observed then), the nearest vehicle ahead that does; when
    /// none does, the gap with the free front; else the frame is dropped.
    fn lane_change_event(
        &mut self,
        change: &LaneChange,
        frames: Vec<Arc<Frame>>,
        world: &World,
        index: &MapIndex,
        out: &mut StepOutput,
    ) {
        if frames.is_empty() {
            return;
        }
        let (v, target) = (change.vehicle, change.target);
        let range = self.config.observation_range;
        let now = world.time;
        let ego = world.vehicle(v);
        let mut labelled = 0;
        let (mut dropped, mut unmatched) = (0, 0);
        let mut last: Option<&Dia> = None;
        for frame in &frames {
            let on_target: Vec<usize> = (0..frame.dias.len())
                .filter(|&k| {
                    frame.dias[k].relation == Relation::Parallel
                        && index
                            .lane_start_on(target, frame.dias[k].key.path)
                            .is_some()
                })
                .collect();
            let bounded_by = |kind: BoundaryKind| {
                on_target
                    .iter()
                    .copied()
                    .find(|&k| frame.dias[k].front.kind == kind)
            };
            let class = change
                .ahead
                .iter()
                .find_map(|u| bounded_by(BoundaryKind::Vehicle(*u)))
                .or_else(|| bounded_by(BoundaryKind::Free));
            let Some(class) = class else {
                if on_target.is_empty() {
                    dropped += 1;
                } else {
                    unmatched += 1;
                }
                continue;
            };
            let dia = &frame.dias[class];
            let y_s2 = match dia.rear.kind {
                BoundaryKind::Vehicle(q) => {
                    let rear = world.vehicle(q);
                    let z = dia.key.path;
                    match (
                        rear.lane.and_then(|l| index.lane_start_on(l, z)),
                        index.lane_start_on(target, z),
                    ) {
                        (Some(sq), Some(se)) if rear.present => ((se + ego.lane_pos - ego.length)
                            - (sq + rear.lane_pos))
                            .clamp(-range, range),
                        _ => range,
                    }
                }
                _ => range,
            };
            out.labelled.push(label_frame(
                frame,
                class,
                ego.odometer,
                y_s2,
                EventKind::LaneChange,
                now,
            ));
            labelled += 1;
            last = Some(dia);
        }
        self.drop_frames(DropReason::TargetLaneNotInGraph, dropped);
        self.drop_frames(DropReason::NoInsertedDia, unmatched);
        out.events.push(InsertionEvent {
            vehicle: ego.name.clone(),
            time: now,
            kind: EventKind::LaneChange,
            point: None,
            x: ego.x,
            y: ego.y,
            leader: change.ahead.first().map(|u| world.name(*u).to_owned()),
            follower: change.follower.map(|u| world.name(u).to_owned()),
            dia: last.map(|d| summary(d, world)),
            labelled_frames: labelled,
            dropped_frames: dropped + unmatched,
        });
    }
}

/// A frame's label for an event at `event_time` where the ego's odometer reads `odometer`.
fn label_frame(
    frame: &Arc<Frame>,
    class: usize,
    odometer: f64,
    y_s2: f64,
    event_kind: EventKind,
    event_time: f64,
) -> LabelledFrame {
    LabelledFrame {
        frame: Arc::clone(frame),
        label: Label {
            class,
            y_s1: odometer - frame.odometer,
            y_s2,
            y_t: event_time - frame.time,
            event_kind,
            event_time,
        },
    }
}

/// The point kind of a topological event, read from its frames' active point.
fn world_point_kind(event: &PendingEvent) -> PointKind {
    event
        .frames
        .iter()
        .find_map(|f| f.active.point_kind)
        .unwrap_or(PointKind::Crossing)
}

/// DESIGN.md: the DIA whose front boundary is the leader (the reference DIA when the
/// leader is the ego's own leader); else the latest earlier passer observed at the frame;
/// else the first DIA of the path the first foe-path follower came from.
pub(crate) fn inserted_class(
    frame: &Frame,
    before: &[VehIx],
    foe_follower_path: Option<PathId>,
) -> Option<usize> {
    for &passer in before {
        let bound = BoundaryKind::Vehicle(passer);
        if frame.dias[0].front.kind == bound {
            return Some(0);
        }
        if let Some(k) = frame.dias.iter().position(|d| d.front.kind == bound) {
            return Some(k);
        }
    }
    // Nobody observed passed before the ego: it went ahead of everyone, into the first
    // DIA of the path its first foe-path follower came from, or (when none followed within
    // T_max) of the path whose first approaching vehicle was nearest the point.
    let first_of = |path: PathId| {
        frame
            .dias
            .iter()
            .position(|d| d.relation == Relation::ThroughPoint && d.key.path == path)
    };
    if let Some(k) = foe_follower_path.and_then(first_of) {
        return Some(k);
    }
    frame
        .dias
        .iter()
        .enumerate()
        .filter(|(k, d)| d.relation == Relation::ThroughPoint && first_of(d.key.path) == Some(*k))
        .min_by(|a, b| {
            (a.1.point_s - a.1.rear.s)
                .total_cmp(&(b.1.point_s - b.1.rear.s))
                .then(a.0.cmp(&b.0))
        })
        .map(|(k, _)| k)
}

fn boundary_name(kind: BoundaryKind, world: &World) -> String {
    match kind {
        BoundaryKind::Vehicle(u) => world.name(u).to_owned(),
        BoundaryKind::Free => "free".into(),
        BoundaryKind::Range => "range".into(),
        BoundaryKind::StopLine(p) => format!("stop:{}", p.0),
        BoundaryKind::RedLight(p) => format!("red:{}", p.0),
    }
}

/// The stable id a DIA keeps across steps: `p<path>|<front>|<rear>`.
pub fn dia_id(dia: &Dia, world_names: impl Fn(u32) -> String) -> String {
    let name = |k: BoundaryKind| match k {
        BoundaryKind::Vehicle(u) => world_names(u),
        BoundaryKind::Free => "free".into(),
        BoundaryKind::Range => "range".into(),
        BoundaryKind::StopLine(p) => format!("stop:{}", p.0),
        BoundaryKind::RedLight(p) => format!("red:{}", p.0),
    };
    format!(
        "p{}|{}|{}",
        dia.key.path.0,
        name(dia.key.front),
        name(dia.key.rear)
    )
}

fn summary(dia: &Dia, world: &World) -> DiaSummary {
    DiaSummary {
        id: dia_id(dia, |u| world.name(u).to_owned()),
        path: dia.key.path.0,
        front: boundary_name(dia.front.kind, world),
        rear: boundary_name(dia.rear.kind, world),
        front_s: dia.front.s,
        rear_s: dia.rear.s,
    }
}
