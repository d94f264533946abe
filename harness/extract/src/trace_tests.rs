//! Hand-built traces with known answers for each case of the paper's Fig. interact_DIA
//! (crossing, merge, lane change, red then green, stop sign two-stage, yield) and the edge
//! cases: a vehicle leaving before the point, ties within one step, an empty road, a
//! vehicle that never passes before the run ends.

use scene::fixtures::NetBuilder;
use scene::{Map, MapConfig};
use sim_api::StepSnapshot;

use crate::fixtures::{DT, Mover, crossing_map, line, trace};
use crate::{
    ActiveKind, DropReason, EventKind, ExtractConfig, Extractor, InsertionEvent, LabelledFrame,
};

struct Run {
    events: Vec<InsertionEvent>,
    labelled: Vec<LabelledFrame>,
    frames: Vec<(f64, String, ActiveKind, usize)>,
    dropped: std::collections::BTreeMap<DropReason, u64>,
    names: Vec<String>,
}

fn run(map: Map, snapshots: &[StepSnapshot]) -> Run {
    let mut ex = Extractor::new(map, ExtractConfig::default());
    let mut r = Run {
        events: Vec::new(),
        labelled: Vec::new(),
        frames: Vec::new(),
        dropped: Default::default(),
        names: Vec::new(),
    };
    for snap in snapshots {
        let out = ex.step(snap);
        for f in &out.frames {
            r.frames.push((
                f.time,
                ex.vehicle_name(f.vehicle).to_owned(),
                f.active.kind,
                f.dias.len(),
            ));
        }
        r.events.extend(out.events);
        r.labelled.extend(out.labelled);
    }
    let out = ex.finish();
    r.events.extend(out.events);
    r.labelled.extend(out.labelled);
    r.dropped = ex.dropped().clone();
    r.names = (0..ex.vehicle_count())
        .map(|i| ex.vehicle_name(i).to_owned())
        .collect();
    r
}

fn labels_of<'a>(r: &'a Run, vehicle: &str) -> Vec<&'a LabelledFrame> {
    r.labelled
        .iter()
        .filter(|l| r.names[l.frame.vehicle as usize] == vehicle)
        .collect()
}

fn we(id: &'static str, s0: f64, v: f64) -> Mover {
    Mover::new(
        id,
        vec!["in_we", "out_we"],
        vec![("in_we_0", 95.0), (":J_0_0", 10.0), ("out_we_0", 95.0)],
        s0,
        v,
    )
}

fn sn(id: &'static str, s0: f64, v: f64) -> Mover {
    Mover::new(
        id,
        vec!["in_sn", "out_sn"],
        vec![("in_sn_0", 95.0), (":J_1_0", 10.0), ("out_sn_0", 95.0)],
        s0,
        v,
    )
}

fn event<'a>(r: &'a Run, vehicle: &str) -> &'a InsertionEvent {
    r.events
        .iter()
        .find(|e| e.vehicle == vehicle)
        .unwrap_or_else(|| panic!("no event for {vehicle}: {:?}", r.events))
}

#[test]
fn crossing_behind_the_vehicle_that_passed_first() {
    // F passes the crossing at t = 0.1 + (98.4 − 40)/10 = 5.94 s; E at 0.1 + 7.16 = 7.26 s.
    let r = run(
        crossing_map(),
        &trace(&[sn("F", 40.0, 10.0), we("E", 30.0, 10.0)], 12.0, None),
    );
    let e = event(&r, "E");
    assert_eq!(e.kind, EventKind::Crossing);
    assert_eq!(e.leader.as_deref(), Some("F"));
    assert!((e.time - 7.26).abs() < 1e-9, "{}", e.time);
    let labels = labels_of(&r, "E");
    assert!(!labels.is_empty());
    for l in &labels {
        let t = l.frame.time;
        // Before F passed, F bounds two gaps on its path: [free, F] (1) and [F, range] (2);
        // E goes behind F. After F passed, F bounds the first gap: [F, range] (1).
        let expected = if t < 5.94 { 2 } else { 1 };
        assert_eq!(l.label.class, expected, "t = {t}");
        assert!((l.label.y_t - (7.26 - t)).abs() < 1e-9);
        assert!(
            (l.label.y_s1 - 10.0 * (7.26 - t)).abs() < 1e-6,
            "{} at {t}",
            l.label.y_s1
        );
        assert_eq!(l.label.y_s2, 80.0, "the rear boundary is the range limit");
        assert!(matches!(l.frame.active.kind, ActiveKind::Topological(_)));
    }
}

#[test]
fn going_first_inserts_into_the_first_gap_of_the_foe_path() {
    // E passes at 7.26 s, F (slower) at 0.1 + (98.4 − 40)/5 = 11.78 s: E took the gap ahead of F.
    let r = run(
        crossing_map(),
        &trace(&[sn("F", 40.0, 5.0), we("E", 30.0, 10.0)], 14.0, None),
    );
    let e = event(&r, "E");
    assert_eq!(e.leader, None);
    assert_eq!(e.follower.as_deref(), Some("F"));
    for l in labels_of(&r, "E") {
        assert_eq!(l.label.class, 1, "[free, F] on F's path");
        assert_eq!(l.frame.dias[1].front.kind, crate::BoundaryKind::Free);
    }
}

#[test]
fn ties_within_one_step_are_ordered_by_interpolated_time() {
    // F crosses after 98.4 − 48.2 = 50.2 m → 5.12 s; E after 101.6 − 51.0 = 50.6 m → 5.16 s:
    // both inside the step (5.1, 5.2], F first.
    let r = run(
        crossing_map(),
        &trace(&[sn("F", 48.2, 10.0), we("E", 51.0, 10.0)], 8.0, None),
    );
    let e = event(&r, "E");
    assert_eq!(e.leader.as_deref(), Some("F"), "{:?}", r.events);
}

#[test]
fn an_empty_road_gives_nothing() {
    let r = run(crossing_map(), &trace(&[], 5.0, None));
    assert!(r.frames.is_empty() && r.events.is_empty() && r.labelled.is_empty());
}

#[test]
fn a_vehicle_that_never_passes_before_the_run_ends_is_dropped() {
    // E stops 10 m before the crossing; F keeps it active.
    let mut e = we("E", 30.0, 10.0);
    e.speed = Box::new(|_, s| if s < 85.0 { 10.0 } else { 0.0 });
    let r = run(crossing_map(), &trace(&[sn("F", 0.0, 2.0), e], 6.0, None));
    assert!(r.events.iter().all(|ev| ev.vehicle != "E"));
    assert!(
        r.dropped.get(&DropReason::RunEnded).copied().unwrap_or(0) > 0,
        "{:?}",
        r.dropped
    );
}

#[test]
fn a_vehicle_leaving_before_the_point_drops_its_frames() {
    let mut e = we("E", 30.0, 10.0);
    e.leave = Some(3.0);
    let r = run(crossing_map(), &trace(&[sn("F", 0.0, 2.0), e], 6.0, None));
    assert!(r.events.iter().all(|ev| ev.vehicle != "E"));
    assert!(
        r.dropped
            .get(&DropReason::VehicleLeft)
            .copied()
            .unwrap_or(0)
            >= 29,
        "{:?}",
        r.dropped
    );
}

/// A main road and a ramp that merge onto `out` (merge point at out's start, (5, 0)).
fn merge_map(ramp_state: &str, ramp_speed: f64, main_speed: f64) -> Map {
    let mut b = NetBuilder::new("priority");
    b.edge("main", &[line((-100.0, 0.0), (-5.0, 0.0))], main_speed)
        .edge("ramp", &[line((-100.0, -20.0), (-5.0, -5.0))], ramp_speed)
        .edge("out", &[line((5.0, 0.0), (100.0, 0.0))], 13.89);
    let main = b.link(("main", 0), ("out", 0), line((-5.0, 0.0), (5.0, 0.0)), "M");
    let ramp = b.link(
        ("ramp", 0),
        ("out", 0),
        line((-5.0, -5.0), (5.0, 0.0)),
        ramp_state,
    );
    b.conflict(main, ramp, Some(ramp));
    Map::build(&b.build(), MapConfig::default())
}

#[test]
fn merge_behind_the_main_road_vehicle() {
    // Main lane 95 m + internal 10 m: M enters `out` at 105 m; ramp 96.17 m + 11.18 m.
    let map = merge_map("M", 13.89, 13.89);
    let ramp_len = ((95.0f64).powi(2) + 15.0f64.powi(2)).sqrt();
    let main_m = Mover::new(
        "M",
        vec!["main", "out"],
        vec![("main_0", 95.0), (":J_0_0", 10.0), ("out_0", 95.0)],
        45.0,
        10.0,
    );
    let ramp_e = Mover::new(
        "E",
        vec!["ramp", "out"],
        vec![
            ("ramp_0", ramp_len),
            (":J_1_0", 125f64.sqrt()),
            ("out_0", 95.0),
        ],
        30.0,
        10.0,
    );
    let r = run(map, &trace(&[main_m, ramp_e], 14.0, None));
    let e = event(&r, "E");
    assert_eq!(e.kind, EventKind::Merge);
    assert_eq!(e.leader.as_deref(), Some("M"));
    let t_m = DT + (105.0 - 45.0) / 10.0;
    assert!(!labels_of(&r, "E").is_empty());
    for l in labels_of(&r, "E") {
        let front = l.frame.dias[l.label.class].front.kind;
        assert!(
            front == crate::BoundaryKind::Vehicle(0) || l.frame.time > t_m,
            "t = {}: {:?}",
            l.frame.time,
            l.frame.dias
        );
    }
}

#[test]
fn a_yield_line_is_two_stage_only_when_the_yielding_road_is_slower() {
    let main_m = || {
        Mover::new(
            "M",
            vec!["main", "out"],
            vec![("main_0", 95.0), (":J_0_0", 10.0), ("out_0", 95.0)],
            40.0,
            3.0,
        )
    };
    let ramp_len = ((95.0f64).powi(2) + 15.0f64.powi(2)).sqrt();
    let ramp_e = || {
        Mover::new(
            "E",
            vec!["ramp", "out"],
            vec![
                ("ramp_0", ramp_len),
                (":J_1_0", 125f64.sqrt()),
                ("out_0", 95.0),
            ],
            40.0,
            8.0,
        )
    };
    // Slower ramp (8 vs 14 m/s): stage one until the virtual stop line, then a stop_line event.
    let slow = run(
        merge_map("m", 8.0, 14.0),
        &trace(&[main_m(), ramp_e()], 12.0, None),
    );
    assert!(
        slow.frames
            .iter()
            .any(|(_, v, a, _)| v == "E" && matches!(a, ActiveKind::Regulatory(_)))
    );
    let stop = event(&slow, "E");
    assert_eq!(stop.kind, EventKind::StopLine);
    // E reaches the virtual stop line (3 m before the 96.17 m line) at 0.1 + (93.17 − 40)/8 s.
    let expected = DT + (ramp_len - 3.0 - 40.0) / 8.0;
    assert!(
        (stop.time - expected).abs() <= 0.1 + 1e-9,
        "{} vs {expected}",
        stop.time
    );
    // Faster ramp: the yield line is skipped and the merge is active at once.
    let fast = run(
        merge_map("m", 14.0, 8.0),
        &trace(&[main_m(), ramp_e()], 12.0, None),
    );
    assert!(
        fast.frames
            .iter()
            .filter(|(_, v, _, _)| v == "E")
            .all(|(_, _, a, _)| matches!(a, ActiveKind::Topological(_)))
    );
}

/// One approach under a signal.
fn signal_map(state: &str) -> Map {
    let mut b = NetBuilder::new(if state == "s" {
        "priority_stop"
    } else {
        "traffic_light"
    });
    b.edge("in", &[line((-100.0, 0.0), (-5.0, 0.0))], 13.89)
        .edge("out", &[line((5.0, 0.0), (100.0, 0.0))], 13.89);
    let l = b.link(("in", 0), ("out", 0), line((-5.0, 0.0), (5.0, 0.0)), state);
    if state != "s" {
        b.signal(l, 0, &["G", "r"]);
    }
    Map::build(&b.build(), MapConfig::default())
}

fn straight(id: &'static str, s0: f64, v: f64) -> Mover {
    Mover::new(
        id,
        vec!["in", "out"],
        vec![("in_0", 95.0), (":J_0_0", 10.0), ("out_0", 95.0)],
        s0,
        v,
    )
}

#[test]
fn red_then_green_ends_stage_one_when_the_light_turns() {
    let mut e = straight("E", 20.0, 10.0);
    e.speed = Box::new(|t, s| if t < 4.0 && s > 80.0 { 0.0 } else { 10.0 });
    let light = |t: f64| {
        if t < 4.0 {
            "r".to_owned()
        } else {
            "G".to_owned()
        }
    };
    let r = run(signal_map("O"), &trace(&[e], 8.0, Some(&light)));
    let ev = event(&r, "E");
    assert_eq!(ev.kind, EventKind::StopLine);
    assert!((ev.time - 4.0).abs() < 1e-9);
    let stage_one: Vec<_> = r
        .labelled
        .iter()
        .filter(|l| l.label.event_kind == EventKind::StopLine)
        .collect();
    assert_eq!(stage_one.len(), 39, "frames at 0.1..3.9 s");
    for l in stage_one {
        assert_eq!(l.label.class, 0);
        assert!(matches!(
            l.frame.dias[0].front.kind,
            crate::BoundaryKind::RedLight(_)
        ));
        assert!((l.label.y_t - (4.0 - l.frame.time)).abs() < 1e-9);
        assert_eq!(l.frame.dias[0].front.v, 0.0);
    }
}

#[test]
fn a_stop_sign_is_two_stage_with_the_virtual_stop_line() {
    let r = run(
        signal_map("s"),
        &trace(&[straight("E", 50.0, 5.0)], 12.0, None),
    );
    let ev = event(&r, "E");
    assert_eq!(ev.kind, EventKind::StopLine);
    // The virtual stop line is 3 m before the 95 m stop line: reached at 0.1 + (92 − 50)/5 = 8.5 s.
    assert!((ev.time - 8.5).abs() <= 0.1 + 1e-9, "{}", ev.time);
    let first = r
        .labelled
        .iter()
        .find(|l| l.label.event_kind == EventKind::StopLine)
        .expect("labelled");
    assert!(
        (first.frame.dias[0].front.s - 92.0).abs() < 1e-9,
        "front bound at the virtual stop line"
    );
}

/// A two-lane road whose left lane alone continues to `out` (the right lane must change
/// over); with `side`, the left lane also turns off to `side`.
fn two_lane_road(side: bool) -> Map {
    let mut b = NetBuilder::new("priority");
    b.edge(
        "road",
        &[
            line((-200.0, -4.8), (-5.0, -4.8)),
            line((-200.0, -1.6), (-5.0, -1.6)),
        ],
        13.89,
    )
    .edge("out", &[line((5.0, -1.6), (100.0, -1.6))], 13.89);
    b.link(
        ("road", 1),
        ("out", 0),
        line((-5.0, -1.6), (5.0, -1.6)),
        "M",
    );
    if side {
        b.edge("side", &[line((5.0, 3.0), (100.0, 60.0))], 13.89);
        b.link(
            ("road", 1),
            ("side", 0),
            line((-5.0, -1.6), (5.0, 3.0)),
            "M",
        );
    }
    Map::build(&b.build(), MapConfig::default())
}

fn lane_change_map() -> Map {
    two_lane_road(false)
}

#[test]
fn a_lane_change_inserts_behind_the_new_leader() {
    let a = Mover::new(
        "A",
        vec!["road", "out"],
        vec![("road_1", 195.0), (":J_0_0", 10.0), ("out_0", 95.0)],
        60.0,
        10.0,
    );
    let b = Mover::new(
        "B",
        vec!["road", "out"],
        vec![("road_1", 195.0), (":J_0_0", 10.0), ("out_0", 95.0)],
        20.0,
        10.0,
    );
    let mut e = Mover::new(
        "E",
        vec!["road", "out"],
        vec![("road_0", 195.0), (":J_0_0", 10.0), ("out_0", 95.0)],
        40.0,
        10.0,
    );
    e.switch = Some((3.0, "road_0", "road_1"));
    let r = run(lane_change_map(), &trace(&[a, b, e], 6.0, None));
    let ev = event(&r, "E");
    assert_eq!(ev.kind, EventKind::LaneChange);
    assert_eq!(ev.leader.as_deref(), Some("A"));
    let labels: Vec<_> = r
        .labelled
        .iter()
        .filter(|l| l.label.event_kind == EventKind::LaneChange)
        .collect();
    assert!(labels.len() >= 25);
    for l in labels {
        let d = &l.frame.dias[l.label.class];
        assert_eq!(d.relation, crate::Relation::Parallel);
        assert_eq!(d.front.kind, crate::BoundaryKind::Vehicle(0), "behind A");
        assert_eq!(d.rear.kind, crate::BoundaryKind::Vehicle(1), "ahead of B");
        // At the change (3.0 s) A's front is at 89 m, E's at 69 m, B's at 49 m:
        // y_s2 = (E front − 5 m) − B front = 15 m.
        assert!((l.label.y_s2 - 15.0).abs() < 1e-6, "{}", l.label.y_s2);
    }
}

/// Vehicle ids in interning order are their indices: a helper for boundary checks.
fn veh(r: &Run, name: &str) -> u32 {
    r.names
        .iter()
        .position(|n| n == name)
        .map(|k| k as u32)
        .unwrap_or_else(|| panic!("{name} never seen"))
}

#[test]
fn a_lane_change_at_the_lane_end_finds_its_leader_on_the_next_lane() {
    // E changes onto road_1 at 3.0 s, 6 m before the lane ends (189 m of 195 m); its new
    // leader A is then 9 m into out_0 (214 m along the route, 25 m ahead), B 10 m behind.
    // At every earlier frame A is before the point d_uo ahead of E, so the target path's
    // gaps are (free, A), (A, B), (B, range): the label is (A, B), not the free gap.
    let route = || vec!["road", "out"];
    let through = || vec![("road_1", 195.0), (":J_0_0", 10.0), ("out_0", 95.0)];
    let a = Mover::new("A", route(), through(), 185.0, 10.0);
    let b = Mover::new("B", route(), through(), 150.0, 10.0);
    let mut e = Mover::new(
        "E",
        route(),
        vec![("road_0", 195.0), (":J_0_0", 10.0), ("out_0", 95.0)],
        160.0,
        10.0,
    );
    e.switch = Some((3.0, "road_0", "road_1"));
    let r = run(lane_change_map(), &trace(&[a, b, e], 3.5, None));
    let ev = event(&r, "E");
    assert_eq!(ev.kind, EventKind::LaneChange);
    assert!(
        (ev.time - 3.0).abs() < 1e-9,
        "at the step the lane id switches"
    );
    assert_eq!(ev.leader.as_deref(), Some("A"), "{ev:?}");
    assert_eq!(ev.follower.as_deref(), Some("B"), "{ev:?}");
    let (a_ix, b_ix) = (veh(&r, "A"), veh(&r, "B"));
    let labels = labels_of(&r, "E");
    assert!(labels.len() >= 25, "{} labels", labels.len());
    for l in labels {
        let d = &l.frame.dias[l.label.class];
        assert_eq!(d.relation, crate::Relation::Parallel);
        assert_eq!(d.front.kind, crate::BoundaryKind::Vehicle(a_ix), "behind A");
        assert_eq!(
            d.rear.kind,
            crate::BoundaryKind::Vehicle(b_ix),
            "ahead of B"
        );
        assert!((l.label.y_t - (3.0 - l.frame.time)).abs() < 1e-9);
    }
}

#[test]
fn a_vehicle_turning_off_ahead_is_not_the_leader_of_a_lane_change() {
    // At E's change (3.0 s, 189 m) S is 5 m into the internal lane to `side` (200 m)
    // and C is 8 m into out_0 (213 m): E's route goes to `out`, so C leads, not S.
    let side_len = (10.0f64.powi(2) + 4.6f64.powi(2)).sqrt();
    let s = Mover::new(
        "S",
        vec!["road", "side"],
        vec![("road_1", 195.0), (":J_1_0", side_len), ("side_0", 110.0)],
        171.0,
        10.0,
    );
    let c = Mover::new(
        "C",
        vec!["road", "out"],
        vec![("road_1", 195.0), (":J_0_0", 10.0), ("out_0", 95.0)],
        184.0,
        10.0,
    );
    let mut e = Mover::new(
        "E",
        vec!["road", "out"],
        vec![("road_0", 195.0), (":J_0_0", 10.0), ("out_0", 95.0)],
        160.0,
        10.0,
    );
    e.switch = Some((3.0, "road_0", "road_1"));
    let r = run(two_lane_road(true), &trace(&[s, c, e], 3.5, None));
    let ev = event(&r, "E");
    assert_eq!(ev.kind, EventKind::LaneChange);
    assert_eq!(ev.leader.as_deref(), Some("C"), "{ev:?}");
    assert_eq!(ev.follower, None, "nobody behind on road_1 within range");
}

/// A two-lane road `a` (a_0 → out_0, a_1 → out_1) and a ramp that merges into out_0
/// (merge point at out_0's start, shared by the a_0 and ramp links).
fn two_lane_merge_map() -> Map {
    let mut nb = NetBuilder::new("priority");
    nb.edge(
        "a",
        &[
            line((-100.0, -4.8), (-5.0, -4.8)),
            line((-100.0, -1.6), (-5.0, -1.6)),
        ],
        13.89,
    )
    .edge("ramp", &[line((-100.0, -30.0), (-5.0, -8.0))], 13.89)
    .edge(
        "out",
        &[
            line((5.0, -4.8), (100.0, -4.8)),
            line((5.0, -1.6), (100.0, -1.6)),
        ],
        13.89,
    );
    let right = nb.link(("a", 0), ("out", 0), line((-5.0, -4.8), (5.0, -4.8)), "M");
    let _left = nb.link(("a", 1), ("out", 1), line((-5.0, -1.6), (5.0, -1.6)), "M");
    let ramp = nb.link(
        ("ramp", 0),
        ("out", 0),
        line((-5.0, -8.0), (5.0, -4.8)),
        "m",
    );
    nb.conflict(right, ramp, Some(ramp));
    Map::build(&nb.build(), MapConfig::default())
}

#[test]
fn leaving_the_junction_onto_the_neighbour_lane_passes_that_lanes_merge_point() {
    // J leaves the junction on out_1 (0.5 m in at 2.1 s) and in the same step SUMO puts it
    // onto out_0, the lane the ramp merges into: it passed out_0's start at 2.05 s. R comes
    // along the ramp after it (out_0 at ~5.2 s), M along a_0 after R (8.6 s).
    let mut j = Mover::new(
        "J",
        vec!["a", "out"],
        vec![("a_1", 95.0), (":J_1_0", 10.0), ("out_1", 95.0)],
        85.5,
        10.0,
    );
    j.switch = Some((2.0, "out_1", "out_0"));
    let m = Mover::new(
        "M",
        vec!["a", "out"],
        vec![("a_0", 95.0), (":J_0_0", 10.0), ("out_0", 95.0)],
        20.0,
        10.0,
    );
    let ramp_len = (95.0f64.powi(2) + 22.0f64.powi(2)).sqrt();
    let via_len = (100.0f64 + 3.2f64.powi(2)).sqrt();
    let r_mover = Mover::new(
        "R",
        vec!["ramp", "out"],
        vec![("ramp_0", ramp_len), (":J_2_0", via_len), ("out_0", 95.0)],
        ramp_len - 40.0,
        10.0,
    );
    let r = run(two_lane_merge_map(), &trace(&[j, m, r_mover], 10.0, None));
    let ev = event(&r, "R");
    assert_eq!(ev.kind, EventKind::Merge);
    assert_eq!(ev.leader.as_deref(), Some("J"), "{:?}", r.events);
    assert_eq!(
        event(&r, "M").leader.as_deref(),
        Some("R"),
        "{:?}",
        r.events
    );
    assert!(
        r.events
            .iter()
            .all(|e| e.vehicle != "J" || e.kind != EventKind::LaneChange),
        "leaving the junction is no lane change"
    );
}

#[test]
fn switching_internal_lanes_does_not_pass_the_other_links_crossing() {
    // E drives along WE and, inside the junction before the crossing, SUMO's lane id
    // switches to SN's internal lane: it came along neither SN's approach nor SN's lane
    // before the crossing, so it did not pass SN's link at the crossing point.
    let mut e = we("E", 80.0, 10.0);
    e.switch = Some((2.0, ":J_0_0", ":J_1_0"));
    let n = sn("N", 60.0, 10.0);
    let r = run(crossing_map(), &trace(&[e, n], 6.0, None));
    let n_ev = event(&r, "N");
    assert_eq!(n_ev.kind, EventKind::Crossing);
    assert_eq!(
        n_ev.leader, None,
        "E never passed on N's link: {:?}",
        r.events
    );
}

#[test]
fn a_vehicle_straddling_the_range_limit_bounds_no_gap_behind_it() {
    // The crossing is at s ≈ 98.4 on F's path, so the 80 m range ends at s ≈ 18.4: F's
    // front bumper (s = 20) is inside it, its rear bumper (s = 15) outside. No gap within
    // range lies behind F, so [F, range] is no candidate (DESIGN.md: the gaps "within the
    // observation range"); once F is wholly inside, it is.
    let mut ex = Extractor::new(crossing_map(), ExtractConfig::default());
    let (mut straddling, mut inside) = (0, 0);
    for snap in &trace(&[sn("F", 20.0, 2.0), we("E", 30.0, 10.0)], 4.0, None) {
        let out = ex.step(snap);
        for f in out
            .frames
            .iter()
            .filter(|f| ex.vehicle_name(f.vehicle) == "E")
        {
            for d in &f.dias {
                assert!(
                    d.front.s > d.rear.s,
                    "t = {}: {:?} has length {}",
                    f.time,
                    d.key,
                    d.front.s - d.rear.s
                );
            }
            let f_bounds_front = |d: &&crate::Dia| matches!(d.key.front, crate::BoundaryKind::Vehicle(u) if ex.vehicle_name(u) == "F");
            let behind_f = f.dias.iter().filter(f_bounds_front).count();
            match behind_f {
                0 => straddling += 1,
                _ => inside += 1,
            }
        }
    }
    assert!(
        straddling > 0 && inside > 0,
        "{straddling} straddling frames, {inside} inside"
    );
}
