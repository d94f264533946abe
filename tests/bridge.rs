//! libsumo in-process through sumo-bridge. Every test holds `support::sumo_lock()`.

use std::path::PathBuf;

use diabench_tests::support;
use sim_api::{Fingerprint, Simulation, StepSnapshot, VehicleId};
use sumo_bridge::{BridgeError, SimInput, StartOptions, StateFields, StateReader, SumoSession};

fn t_scene() -> StartOptions {
    StartOptions::new(SimInput::Config(support::fixture(
        "t_priority_stop/scene.sumocfg",
    )))
}

/// Runs `steps` steps and returns the fingerprint and the last snapshot's vehicle count.
fn run_fingerprint(options: &StartOptions, steps: usize) -> (Fingerprint, usize) {
    let mut session = SumoSession::start(options).expect("start");
    let mut fingerprint = Fingerprint::default();
    let mut vehicles = 0;
    for _ in 0..steps {
        let snapshot = session.step().expect("step");
        fingerprint.mix(snapshot);
        vehicles = snapshot.vehicles.len();
    }
    session.close().expect("close");
    (fingerprint, vehicles)
}

#[test]
fn start_step_read_close() {
    let _sumo = support::sumo_lock();
    let mut session = SumoSession::start(&t_scene()).expect("start");
    let mut departed = 0;
    let mut saw_stop_at_sign = false;
    for i in 1..=600 {
        let snapshot = session.step().expect("step");
        assert!(
            (snapshot.time - f64::from(i) * 0.1).abs() < 1e-9,
            "10 Hz steps"
        );
        departed += snapshot.departed.len();
        for d in &snapshot.departed {
            assert!(d.length > 0.0 && !d.route.is_empty(), "{d:?}");
        }
        for v in &snapshot.vehicles {
            assert!(
                v.x.is_finite() && v.y.is_finite() && v.speed >= 0.0,
                "{v:?}"
            );
            assert!((0.0..360.0).contains(&v.heading_deg), "{v:?}");
            // Stop sign on the minor approach: vehicles there come to a halt at the line.
            if v.lane.as_str() == "SC_0" && v.speed < 0.01 && v.lane_pos > 190.0 {
                saw_stop_at_sign = true;
            }
        }
        assert_eq!(snapshot.collisions, 0);
        assert_eq!(snapshot.teleports, 0);
    }
    assert!(departed > 5, "vehicles departed: {departed}");
    assert!(
        saw_stop_at_sign,
        "a minor vehicle should stop at the stop line"
    );
    assert!(session.has_pending_vehicles());
    session.close().expect("close");
}

#[test]
fn one_seed_gives_identical_state_hashes_and_restart_works() {
    let _sumo = support::sumo_lock();
    let options = t_scene().with_seed(7);
    let (a, vehicles) = run_fingerprint(&options, 1200);
    let (b, _) = run_fingerprint(&options, 1200);
    assert!(vehicles > 0);
    assert_eq!(a, b, "same seed, same process, restarted: identical hashes");
    let (c, _) = run_fingerprint(&t_scene().with_seed(8), 1200);
    assert_ne!(a, c, "another seed gives another run");
}

#[test]
fn a_second_concurrent_session_is_refused() {
    let _sumo = support::sumo_lock();
    let first = SumoSession::start(&t_scene()).expect("start");
    let second = SumoSession::start(&t_scene());
    assert!(
        matches!(second, Err(BridgeError::AlreadyRunning)),
        "{second:?}"
    );
    first.close().expect("close");
    // Once closed, the slot is free again.
    SumoSession::start(&t_scene())
        .expect("restart")
        .close()
        .expect("close");
}

#[test]
fn a_missing_net_is_a_typed_error_naming_the_file() {
    let _sumo = support::sumo_lock();
    let missing = PathBuf::from("/nonexistent/scene.net.xml");
    let err = SumoSession::start(&StartOptions::new(SimInput::NetRoutes {
        net: missing.clone(),
        routes: vec![],
    }))
    .expect_err("missing net");
    assert!(
        matches!(&err, BridgeError::MissingInput { path, .. } if *path == missing),
        "{err}"
    );
    // A config naming a missing net is caught too.
    let dir = tempfile::tempdir().expect("tempdir");
    let cfg = dir.path().join("x.sumocfg");
    std::fs::write(
        &cfg,
        r#"<configuration><input><net-file value="gone.net.xml"/></input></configuration>"#,
    )
    .expect("write");
    let err = SumoSession::start(&StartOptions::new(SimInput::Config(cfg))).expect_err("missing");
    assert!(err.to_string().contains("gone.net.xml"), "{err}");
    // Nothing was left running.
    SumoSession::start(&t_scene())
        .expect("start after errors")
        .close()
        .expect("close");
}

#[test]
fn a_bad_route_is_a_typed_sumo_error_and_the_next_start_works() {
    let _sumo = support::sumo_lock();
    let dir = tempfile::tempdir().expect("tempdir");
    let routes = dir.path().join("bad.rou.xml");
    std::fs::write(
        &routes,
        r#"<routes><vType id="car"/><vehicle id="x" type="car" depart="0"><route edges="WC NOPE"/></vehicle></routes>"#,
    )
    .expect("write");
    let options = StartOptions::new(SimInput::NetRoutes {
        net: support::fixture("t_priority_stop/scene.net.xml"),
        routes: vec![routes],
    });
    let err = SumoSession::start(&options).expect_err("bad route");
    match &err {
        BridgeError::Sumo { kind, message, .. } => {
            assert_eq!(kind, "TraCIException");
            assert!(message.contains("NOPE"), "{message}");
        }
        other => panic!("expected a SUMO error, got {other}"),
    }
    SumoSession::start(&t_scene())
        .expect("start after error")
        .close()
        .expect("close");
}

#[test]
fn an_unknown_vehicle_is_a_typed_error_and_the_session_goes_on() {
    let _sumo = support::sumo_lock();
    let mut session = SumoSession::start(&t_scene()).expect("start");
    for _ in 0..50 {
        session.step().expect("step");
    }
    let err = session
        .vehicle_route(&VehicleId::new("doesnotexist"))
        .expect_err("unknown vehicle");
    assert!(
        matches!(&err, BridgeError::Sumo { message, .. } if message.contains("doesnotexist")),
        "{err}"
    );
    // A natively driven session answers through Python's libsumo, which must be the
    // same library holding the same simulation: a vehicle it runs has its route.
    let known = session.snapshot().vehicles.first().map(|v| v.id.clone());
    let id = known.expect("vehicles after 5 s");
    assert!(!session.vehicle_route(&id).expect("route").is_empty());
    session.step().expect("still steps");
    session.close().expect("close");
}

#[test]
fn dropping_a_session_frees_the_slot() {
    let _sumo = support::sumo_lock();
    {
        let mut session = SumoSession::start(&t_scene()).expect("start");
        session.step().expect("step");
    }
    SumoSession::start(&t_scene())
        .expect("start after drop")
        .close()
        .expect("close");
}

#[test]
fn a_session_that_failed_refuses_further_steps() {
    let _sumo = support::sumo_lock();
    // SUMO reads route files ahead in 200 s chunks (it stops at the first departure past
    // the chunk), so a bad route departing at 400 s behind one at 300 s fails a step.
    let dir = tempfile::tempdir().expect("tempdir");
    let routes = dir.path().join("late.rou.xml");
    std::fs::write(
        &routes,
        r#"<routes><vType id="car"/><vehicle id="ok" type="car" depart="0"><route edges="WC CE"/></vehicle><vehicle id="ok2" type="car" depart="300"><route edges="WC CE"/></vehicle><vehicle id="bad" type="car" depart="400"><route edges="WC NOPE"/></vehicle></routes>"#,
    )
    .expect("write");
    let options = StartOptions::new(SimInput::NetRoutes {
        net: support::fixture("t_priority_stop/scene.net.xml"),
        routes: vec![routes],
    });
    let mut session = SumoSession::start(&options).expect("the first chunk is fine");
    let mut failure = None;
    for _ in 0..5000 {
        if let Err(e) = session.step() {
            failure = Some(e);
            break;
        }
    }
    let failure = failure.expect("the late bad route fails a step");
    assert!(
        matches!(&failure, BridgeError::Sumo { message, .. } if message.contains("NOPE")),
        "{failure}"
    );
    let again = session
        .step()
        .map(|_| ())
        .expect_err("a failed session cannot step");
    assert!(matches!(again, BridgeError::Failed(_)), "{again}");
    drop(session);
    SumoSession::start(&t_scene())
        .expect("a fresh start works")
        .close()
        .expect("close");
}

/// Every snapshot of `steps` steps, read by `reader` with `fields`.
fn record(
    options: &StartOptions,
    reader: StateReader,
    fields: StateFields,
    steps: usize,
) -> Vec<StepSnapshot> {
    let options = options.clone().with_reader(reader).with_fields(fields);
    let mut session = SumoSession::start(&options).expect("start");
    assert_eq!(
        session.state_reader(),
        (reader, None),
        "the {reader:?} reader must be the one in use"
    );
    let steps = (0..steps)
        .map(|_| session.step().expect("step").clone())
        .collect();
    session.close().expect("close");
    steps
}

/// The native reader calls the same libsumo getters as `diabench_bridge.read()`, so it
/// must give the same snapshot, bit for bit, at every step: with all values, and with
/// extraction's (where position, angle and next signal are left out, and the rest equal).
#[test]
fn the_native_reader_reads_what_the_python_reader_reads() {
    let _sumo = support::sumo_lock();
    let scenes = support::scenes();
    let picked: Vec<_> = scenes
        .iter()
        .filter(|s| {
            let name = s.to_string_lossy();
            name.contains("traffic-light") || name.contains("merge-zipper")
        })
        .collect();
    assert!(picked.len() >= 3, "{scenes:?}");
    for scene in picked {
        let options = StartOptions::new(SimInput::Config(scene.join("scene.sumocfg")));
        let python = record(&options, StateReader::Python, StateFields::ALL, 900);
        let native = record(&options, StateReader::Native, StateFields::ALL, 900);
        let vehicles: usize = native.iter().map(|s| s.vehicles.len()).sum();
        let signals = native
            .iter()
            .flat_map(|s| &s.vehicles)
            .filter(|v| v.next_signal.is_some())
            .count();
        assert!(
            vehicles > 1000,
            "{}: {vehicles} vehicle-steps",
            scene.display()
        );
        if scene.to_string_lossy().contains("traffic-light") {
            assert!(signals > 100, "{}: {signals} next signals", scene.display());
        }
        for (step, (p, n)) in python.iter().zip(&native).enumerate() {
            assert_eq!(p, n, "{} step {step}", scene.display());
        }
        assert_eq!(python.len(), native.len());

        let lean = record(&options, StateReader::Native, StateFields::EXTRACTION, 900);
        let lean_python = record(&options, StateReader::Python, StateFields::EXTRACTION, 900);
        for (step, ((full, n), p)) in native.iter().zip(&lean).zip(&lean_python).enumerate() {
            let mut expected = full.clone();
            for v in &mut expected.vehicles {
                (v.x, v.y, v.heading_deg, v.next_signal) = (0.0, 0.0, 0.0, None);
            }
            for lean in [n, p] {
                assert!(lean.vehicles.iter().all(|v| v.x.is_nan()
                    && v.y.is_nan()
                    && v.heading_deg.is_nan()
                    && v.next_signal.is_none()));
                let mut lean = lean.clone();
                for v in &mut lean.vehicles {
                    (v.x, v.y, v.heading_deg) = (0.0, 0.0, 0.0);
                }
                assert_eq!(lean, expected, "{} step {step}", scene.display());
            }
        }
    }
}

/// A session reads with the reader DIABENCH_STATE_READER names (native when unset) and
/// never falls back in silence with the pinned libsumo.
#[test]
fn a_session_uses_the_reader_the_environment_names() {
    let _sumo = support::sumo_lock();
    let session = SumoSession::start(&t_scene()).expect("start");
    let wanted = StateReader::from_env().expect("DIABENCH_STATE_READER");
    assert_eq!(session.state_reader(), (wanted, None));
    // The native reader's session starts and steps SUMO from Rust, without Python.
    assert_eq!(session.driven_from_rust(), wanted == StateReader::Native);
    session.close().expect("close");
    let python = StartOptions {
        reader: Some(StateReader::Python),
        ..t_scene()
    };
    let session = SumoSession::start(&python).expect("start");
    assert!(!session.driven_from_rust());
    assert_eq!(session.state_reader(), (StateReader::Python, None));
    session.close().expect("close");
}

/// The closed loop's controlled vehicles (issue 32): with SUMO's right-of-way check off
/// (`closed_loop::SpeedMode::CONTROLLED`: car-following kept) and their speed held at
/// 50 km/h, the vehicles from the stop-controlled minor road drive into the major road's
/// traffic and SUMO reports the collisions (junction checks are on); the same ten
/// minutes left to SUMO's model have none.
#[test]
fn vehicles_driven_without_the_right_of_way_collide_and_sumo_driven_ones_do_not() {
    use closed_loop::SpeedMode;
    use std::collections::BTreeSet;
    let _sumo = support::sumo_lock();
    let run = |controlled: bool| {
        let mut session = SumoSession::start(&t_scene().with_seed(3)).expect("start");
        let (mut minor, mut colliding) = (BTreeSet::new(), BTreeSet::new());
        for _ in 0..6000 {
            let departed: Vec<VehicleId> = session
                .step()
                .expect("step")
                .departed
                .iter()
                .filter(|d| d.route.first().map(String::as_str) == Some("SC"))
                .map(|d| d.id.clone())
                .collect();
            for id in departed {
                if controlled {
                    session
                        .set_speed_mode(&id, SpeedMode::CONTROLLED.0)
                        .expect("speed mode");
                    session.set_speed(&id, 13.9).expect("speed");
                }
                minor.insert(id);
            }
            colliding.extend(session.colliding_vehicles().expect("collisions"));
        }
        session.close().expect("close");
        (minor, colliding)
    };
    let (minor, by_sumo) = run(false);
    assert!(
        minor.len() >= 20,
        "{} minor-road vehicles in 600 s",
        minor.len()
    );
    assert!(
        by_sumo.is_empty(),
        "SUMO's own drivers collided: {by_sumo:?}"
    );
    let (controlled, collided) = run(true);
    assert_eq!(
        controlled, minor,
        "the same vehicles depart either way (one seed)"
    );
    assert!(
        collided.iter().any(|id| controlled.contains(id)),
        "no controlled vehicle collided: {collided:?}"
    );
}
