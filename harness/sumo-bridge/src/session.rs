//! One running SUMO simulation, stepped and read from Rust.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use pyo3::prelude::*;
use pyo3::types::{PyModule, PyTuple};
use sim_api::install::SumoInstall;
use sim_api::{
    BestLanes, DepartedVehicle, JunctionFoe, LaneId, LaneLink, NextSignal, SignalState, SimQueries,
    Simulation, StepSnapshot, StepTiming, VehicleId, VehicleState,
};

use crate::native::{NativeReader, NativeSim};
use crate::python::{bridge_module, describe};
use crate::{BridgeError, StartOptions, StateFields, StateReader};

/// Set while a session exists: libsumo silently *replaces* a running simulation on a
/// second start (notes §3), so the bridge refuses instead.
static SESSION_ACTIVE: AtomicBool = AtomicBool::new(false);

#[derive(Debug)]
enum Health {
    Running,
    /// A call failed; SUMO's state is unknown, so the session refuses further steps.
    Failed(String),
    Closed,
}

/// How this session reads each step's state.
#[derive(Debug)]
enum Reader {
    Native(NativeReader),
    /// `fallback`: why the native reader is not in use, when it was asked for.
    Python {
        fields: StateFields,
        fallback: Option<String>,
    },
}

impl Reader {
    /// The reader `wanted` asks for, bound to the loaded `libsumo` library; the Python
    /// one (with the reason) where the native one cannot bind.
    fn bind(wanted: StateReader, libsumo: &str, fields: StateFields) -> Self {
        let python = |fallback| Self::Python { fields, fallback };
        match wanted {
            StateReader::Python => python(None),
            StateReader::Native => match NativeReader::open(libsumo, fields) {
                Ok(native) => Self::Native(native),
                Err(why) => python(Some(why)),
            },
        }
    }
}

/// How this session drives SUMO.
#[derive(Debug)]
enum Driver {
    /// libsumo loaded and driven from Rust (`native::NativeSim`); the Python bridge is
    /// imported only for the queries it alone answers, and must find this same library.
    Native { sim: NativeSim, libsumo: PathBuf },
    /// Through the Python bridge module (the Python state reader, or no native API).
    Python(Py<PyModule>),
}

/// A running libsumo simulation. At most one exists per process.
#[derive(Debug)]
pub struct SumoSession {
    driver: Driver,
    reader: Reader,
    snapshot: StepSnapshot,
    health: Health,
    pending: bool,
    timing: StepTiming,
}

impl SumoSession {
    /// Starts SUMO. Fails with [`BridgeError::AlreadyRunning`] while another session lives.
    pub fn start(options: &StartOptions) -> Result<Self, BridgeError> {
        options.check_inputs()?;
        // Before SUMO starts: a bad choice must not leave a simulation behind.
        let wanted = options.reader.map_or_else(StateReader::from_env, Ok)?;
        if SESSION_ACTIVE
            .compare_exchange(false, true, Ordering::AcqRel, Ordering::Acquire)
            .is_err()
        {
            return Err(BridgeError::AlreadyRunning);
        }
        let started = match wanted {
            StateReader::Native => Self::start_native(options),
            StateReader::Python => None,
        };
        let started = started.unwrap_or_else(|| Self::start_python(options, wanted));
        if started.is_err() {
            SESSION_ACTIVE.store(false, Ordering::Release);
        }
        let (driver, reader) = started?;
        Ok(Self {
            driver,
            reader,
            snapshot: StepSnapshot::default(),
            health: Health::Running,
            pending: true,
            timing: StepTiming::default(),
        })
    }

    /// SUMO started from Rust, without importing Python's libsumo; `None` where that
    /// library cannot be driven natively (the Python start then runs as before).
    fn start_native(options: &StartOptions) -> Option<Result<(Driver, Reader), BridgeError>> {
        let libsumo = native_libsumo_path().ok()?;
        let sim = NativeSim::open(&libsumo).ok()?;
        Some(
            sim.start(&options.to_args(), options.fields)
                .map(|reader| (Driver::Native { sim, libsumo }, Reader::Native(reader))),
        )
    }

    /// SUMO started through the Python bridge; the reader `wanted` bound to its libsumo.
    fn start_python(
        options: &StartOptions,
        wanted: StateReader,
    ) -> Result<(Driver, Reader), BridgeError> {
        let (module, libsumo) =
            crate::embed::attach(|py| -> Result<(Py<PyModule>, String), BridgeError> {
                let module = bridge_module(py)?;
                let started = module
                    .call_method1("start", (options.to_args(),))
                    .and_then(|_| module.call_method0("libsumo_path")?.extract::<String>());
                match started {
                    Ok(libsumo) => Ok((module.unbind(), libsumo)),
                    Err(e) => {
                        // A failed start may leave libsumo half-loaded; close it so the next
                        // start begins clean (errors from that close carry no news).
                        let _ = module.call_method0("close");
                        Err(sumo_error(py, "start", &e))
                    }
                }
            })?;
        let reader = Reader::bind(wanted, &libsumo, options.fields);
        Ok((Driver::Python(module), reader))
    }

    /// The reader in use, and why it is not the native one when that was asked for
    /// (a libsumo that does not export the C++ API the reader was built against).
    pub fn state_reader(&self) -> (StateReader, Option<&str>) {
        match &self.reader {
            Reader::Native(_) => (StateReader::Native, None),
            Reader::Python { fallback, .. } => (StateReader::Python, fallback.as_deref()),
        }
    }

    /// Whether SUMO was started and is stepped from Rust (the native reader's sessions,
    /// where the library allows it), not through the Python bridge.
    pub fn driven_from_rust(&self) -> bool {
        matches!(self.driver, Driver::Native { .. })
    }

    /// The state after the last step (empty before the first).
    pub fn snapshot(&self) -> &StepSnapshot {
        &self.snapshot
    }

    pub fn last_timing(&self) -> StepTiming {
        self.timing
    }

    /// A vehicle's route (edge ids). Unknown vehicles are a typed SUMO error.
    pub fn vehicle_route(&self, vehicle: &VehicleId) -> Result<Vec<String>, BridgeError> {
        self.query("vehicle.getRoute", |m| {
            m.call_method1("route", (vehicle.as_str(),))?.extract()
        })
    }

    /// SUMO's conflict zones within `distance` m ahead of a vehicle.
    ///
    /// libsumo 1.28 crashes the process (a null junction logic) when the look-ahead
    /// reaches an internal lane of a junction without right-of-way logic (type
    /// `unregulated`) that has foe lanes: keep `distance` within junctions that have
    /// logic (the oracle does, see `oracle::Oracle`).
    pub fn junction_foes(
        &self,
        vehicle: &VehicleId,
        distance: f64,
    ) -> Result<Vec<JunctionFoe>, BridgeError> {
        type Raw = (String, f64, f64, f64, f64, String, String, bool, bool);
        let raw: Vec<Raw> = self.query("vehicle.getJunctionFoes", |m| {
            m.call_method1("junction_foes", (vehicle.as_str(), distance))?
                .extract()
        })?;
        Ok(raw
            .into_iter()
            .map(|f| JunctionFoe {
                foe: VehicleId::new(f.0),
                ego_dist: f.1,
                foe_dist: f.2,
                ego_exit_dist: f.3,
                foe_exit_dist: f.4,
                ego_lane: LaneId::new(f.5),
                foe_lane: LaneId::new(f.6),
                ego_response: f.7,
                foe_response: f.8,
            })
            .collect())
    }

    /// SUMO's leader along the vehicle's best lanes (across junctions), with the gap from
    /// its front plus minGap to the leader's back; `None` when there is none (notes §7).
    /// `distance` is a minimum look-ahead, not a cap.
    pub fn leader(
        &self,
        vehicle: &VehicleId,
        distance: f64,
    ) -> Result<Option<(VehicleId, f64)>, BridgeError> {
        let found: Option<(String, f64)> = self.query("vehicle.getLeader", |m| {
            m.call_method1("leader", (vehicle.as_str(), distance))?
                .extract()
        })?;
        Ok(found.map(|(id, gap)| (VehicleId::new(id), gap)))
    }

    /// SUMO's follower, with the gap from its front plus its minGap to the ego's back;
    /// `None` when there is none (libsumo 1.28 answers `('', -1)`, mapped here).
    pub fn follower(
        &self,
        vehicle: &VehicleId,
        distance: f64,
    ) -> Result<Option<(VehicleId, f64)>, BridgeError> {
        let found: Option<(String, f64)> = self.query("vehicle.getFollower", |m| {
            m.call_method1("follower", (vehicle.as_str(), distance))?
                .extract()
        })?;
        Ok(found.map(|(id, gap)| (VehicleId::new(id), gap)))
    }

    /// The vehicle's best lanes (`vehicle.getBestLanes`): per lane of its current edge (in
    /// a junction: of the next edge), the normal lanes it would drive along its route.
    pub fn best_lanes(&self, vehicle: &VehicleId) -> Result<Vec<BestLanes>, BridgeError> {
        type Raw = (String, f64, f64, i32, bool, Vec<String>);
        let raw: Vec<Raw> = self.query("vehicle.getBestLanes", |m| {
            m.call_method1("best_lanes", (vehicle.as_str(),))?.extract()
        })?;
        Ok(raw
            .into_iter()
            .map(|b| BestLanes {
                lane: LaneId::new(b.0),
                length: b.1,
                occupation: b.2,
                offset: b.3,
                allows_continuation: b.4,
                continuation: b.5.into_iter().map(LaneId::new).collect(),
            })
            .collect())
    }

    /// The vehicle's length, m.
    pub fn vehicle_length(&self, vehicle: &VehicleId) -> Result<f64, BridgeError> {
        self.query("vehicle.getLength", |m| {
            m.call_method1("vehicle_length", (vehicle.as_str(),))?
                .extract()
        })
    }

    /// The vehicle's minGap, m.
    pub fn min_gap(&self, vehicle: &VehicleId) -> Result<f64, BridgeError> {
        self.query("vehicle.getMinGap", |m| {
            m.call_method1("min_gap", (vehicle.as_str(),))?.extract()
        })
    }

    /// A lane's outgoing links (`lane.getLinks`): the lane each leads to and its first
    /// internal lane, enough to rebuild the internal-lane chain of every link.
    pub fn lane_links(&self, lane: &LaneId) -> Result<Vec<LaneLink>, BridgeError> {
        let raw: Vec<(String, String)> = self.query("lane.getLinks", |m| {
            m.call_method1("lane_links", (lane.as_str(),))?.extract()
        })?;
        Ok(raw
            .into_iter()
            .map(|(to, via)| LaneLink {
                to: LaneId::new(to),
                via: (!via.is_empty()).then(|| LaneId::new(via)),
            })
            .collect())
    }

    /// A lane's length in SUMO's units.
    pub fn lane_length(&self, lane: &LaneId) -> Result<f64, BridgeError> {
        self.query("lane.getLength", |m| {
            m.call_method1("lane_length", (lane.as_str(),))?.extract()
        })
    }

    /// Sets SUMO's speed-mode bits of a vehicle (`vehicle.setSpeedMode`): a closed-loop
    /// controlled vehicle keeps its car-following but not the right of way
    /// (`closed_loop::SpeedMode`).
    pub fn set_speed_mode(&self, vehicle: &VehicleId, mode: i32) -> Result<(), BridgeError> {
        self.query("vehicle.setSpeedMode", |m| {
            m.call_method1("set_speed_mode", (vehicle.as_str(), mode))
                .map(drop)
        })
    }

    /// Sets a vehicle's speed from the next step on (`vehicle.setSpeed`); a negative
    /// speed hands it back to SUMO's own model.
    pub fn set_speed(&self, vehicle: &VehicleId, speed: f64) -> Result<(), BridgeError> {
        self.query("vehicle.setSpeed", |m| {
            m.call_method1("set_speed", (vehicle.as_str(), speed))
                .map(drop)
        })
    }

    /// The vehicles SUMO found colliding in the last step (junction checks are on).
    pub fn colliding_vehicles(&self) -> Result<Vec<VehicleId>, BridgeError> {
        let ids: Vec<String> = self.query("simulation.getCollidingVehiclesIDList", |m| {
            m.call_method0("colliding_vehicles")?.extract()
        })?;
        Ok(ids.into_iter().map(VehicleId::new).collect())
    }

    /// One query into the bridge module. A failed query (an unknown id) is the caller's
    /// mistake, not a broken simulation, so the session stays healthy.
    fn query<T>(
        &self,
        call: &'static str,
        ask: impl FnOnce(&Bound<'_, PyModule>) -> PyResult<T>,
    ) -> Result<T, BridgeError> {
        self.check_health()?;
        crate::embed::attach(|py| {
            let module = self.bridge(py)?;
            ask(&module).map_err(|e| sumo_error(py, call, &e))
        })
    }

    /// The Python bridge module. A natively driven session imports it on first use and
    /// checks that Python's libsumo is the library the simulation runs in (another one
    /// first on `sys.path` would hold no simulation).
    fn bridge<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyModule>, BridgeError> {
        match &self.driver {
            Driver::Python(module) => Ok(module.bind(py).clone()),
            Driver::Native { libsumo, .. } => {
                let module = bridge_module(py)?;
                let theirs: String = module
                    .call_method0("libsumo_path")
                    .and_then(|p| p.extract())
                    .map_err(|e| sumo_error(py, "libsumo_path", &e))?;
                let same = |p: &std::path::Path| std::fs::canonicalize(p).ok();
                if same(libsumo) != same(std::path::Path::new(&theirs)) {
                    return Err(BridgeError::Python {
                        message: format!(
                            "the embedded Python imports libsumo from {theirs}, not {} where this simulation runs",
                            libsumo.display()
                        ),
                    });
                }
                Ok(module)
            }
        }
    }

    /// Closes SUMO and frees the process's session slot.
    pub fn close(mut self) -> Result<(), BridgeError> {
        self.shutdown()
    }

    fn shutdown(&mut self) -> Result<(), BridgeError> {
        let result = match &self.driver {
            Driver::Native { sim, .. } => sim.close(),
            Driver::Python(module) => crate::embed::attach(|py| {
                module
                    .bind(py)
                    .call_method0("close")
                    .map(|_| ())
                    .map_err(|e| sumo_error(py, "close", &e))
            }),
        };
        self.health = Health::Closed;
        SESSION_ACTIVE.store(false, Ordering::Release);
        result
    }

    fn check_health(&self) -> Result<(), BridgeError> {
        match &self.health {
            Health::Running => Ok(()),
            Health::Failed(why) => Err(BridgeError::Failed(why.clone())),
            Health::Closed => Err(BridgeError::Failed("the session was closed".into())),
        }
    }

    fn step_and_read(&mut self) -> Result<(), BridgeError> {
        let t0 = Instant::now();
        match &self.driver {
            Driver::Native { sim, .. } => sim.step()?,
            Driver::Python(module) => crate::embed::attach(|py| {
                module
                    .bind(py)
                    .call_method0("step")
                    .map(|_| ())
                    .map_err(|e| sumo_error(py, "simulationStep", &e))
            })?,
        }
        let t1 = Instant::now();
        self.pending = match (&self.reader, &self.driver) {
            (Reader::Native(native), _) => native.read(&mut self.snapshot)?,
            (Reader::Python { fields, .. }, Driver::Python(module)) => {
                crate::embed::attach(|py| {
                    let state = module
                        .bind(py)
                        .call_method1("read", (fields.pose, fields.next_signal))
                        .map_err(|e| sumo_error(py, "read", &e))?;
                    fill_snapshot(&state, &mut self.snapshot)
                })?
            }
            // start_native only ever pairs with the native reader.
            (Reader::Python { .. }, Driver::Native { .. }) => {
                return Err(BridgeError::Failed(
                    "internal error: a natively driven session with the Python reader".into(),
                ));
            }
        };
        let t2 = Instant::now();
        self.timing = StepTiming {
            sim_step_ns: nanos(t1 - t0),
            read_ns: nanos(t2 - t1),
        };
        Ok(())
    }
}

/// Where the venv's `_libsumo.so` is, found without importing Python's libsumo: the
/// file the embedded Python would load (`SITE/libsumo/_libsumo*.so`).
fn native_libsumo_path() -> Result<PathBuf, String> {
    let install = SumoInstall::locate().map_err(|e| e.to_string())?;
    let dir = install.site_packages().join("libsumo");
    let entries = std::fs::read_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .find(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("_libsumo") && n.ends_with(".so"))
        })
        .ok_or_else(|| format!("{}: no _libsumo*.so", dir.display()))
}

/// The oracle's questions (crate `oracle`), answered by libsumo. Takes `&self`, so a
/// caller can hold the step's snapshot while it asks.
impl SimQueries for SumoSession {
    type Error = BridgeError;

    fn junction_foes(
        &self,
        vehicle: &VehicleId,
        distance: f64,
    ) -> Result<Vec<JunctionFoe>, BridgeError> {
        SumoSession::junction_foes(self, vehicle, distance)
    }

    fn leader(
        &self,
        vehicle: &VehicleId,
        distance: f64,
    ) -> Result<Option<(VehicleId, f64)>, BridgeError> {
        SumoSession::leader(self, vehicle, distance)
    }

    fn follower(
        &self,
        vehicle: &VehicleId,
        distance: f64,
    ) -> Result<Option<(VehicleId, f64)>, BridgeError> {
        SumoSession::follower(self, vehicle, distance)
    }

    fn best_lanes(&self, vehicle: &VehicleId) -> Result<Vec<BestLanes>, BridgeError> {
        SumoSession::best_lanes(self, vehicle)
    }

    fn vehicle_length(&self, vehicle: &VehicleId) -> Result<f64, BridgeError> {
        SumoSession::vehicle_length(self, vehicle)
    }

    fn min_gap(&self, vehicle: &VehicleId) -> Result<f64, BridgeError> {
        SumoSession::min_gap(self, vehicle)
    }

    fn lane_links(&self, lane: &LaneId) -> Result<Vec<LaneLink>, BridgeError> {
        SumoSession::lane_links(self, lane)
    }

    fn lane_length(&self, lane: &LaneId) -> Result<f64, BridgeError> {
        SumoSession::lane_length(self, lane)
    }
}

impl Simulation for SumoSession {
    type Error = BridgeError;

    fn step(&mut self) -> Result<&StepSnapshot, BridgeError> {
        self.check_health()?;
        if let Err(e) = self.step_and_read() {
            self.health = Health::Failed(e.to_string());
            return Err(e);
        }
        Ok(&self.snapshot)
    }

    fn has_pending_vehicles(&self) -> bool {
        self.pending
    }

    fn snapshot(&self) -> &StepSnapshot {
        &self.snapshot
    }

    fn last_step_timing(&self) -> StepTiming {
        self.timing
    }
}

impl Drop for SumoSession {
    fn drop(&mut self) {
        if !matches!(self.health, Health::Closed) {
            // Drop cannot report; an explicit `close` does.
            let _ = self.shutdown();
        }
    }
}

fn nanos(d: std::time::Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

fn sumo_error(py: Python<'_>, call: &'static str, err: &PyErr) -> BridgeError {
    let (kind, message) = describe(py, err);
    BridgeError::Sumo {
        call,
        kind,
        message,
    }
}

fn protocol(e: PyErr) -> BridgeError {
    BridgeError::Protocol {
        call: "read",
        message: e.to_string(),
    }
}

type NextTls = Option<(String, i32, f64, String)>;

/// Converts `diabench_bridge.read()`'s columns into the snapshot, reusing its buffers.
/// Returns whether vehicles are still running or pending.
fn fill_snapshot(state: &Bound<'_, PyAny>, out: &mut StepSnapshot) -> Result<bool, BridgeError> {
    let state = state.cast::<PyTuple>().map_err(|e| BridgeError::Protocol {
        call: "read",
        message: e.to_string(),
    })?;
    let item = |i: usize| state.get_item(i).map_err(protocol);
    out.time = item(0)?.extract().map_err(protocol)?;

    let columns = item(1)?;
    let col = |i: usize| columns.get_item(i).map_err(protocol);
    let ids: Vec<String> = col(0)?.extract().map_err(protocol)?;
    let positions: Option<Vec<(f64, f64)>> = col(1)?.extract().map_err(protocol)?;
    let angles: Option<Vec<f64>> = col(2)?.extract().map_err(protocol)?;
    let speeds: Vec<f64> = col(3)?.extract().map_err(protocol)?;
    let accels: Vec<f64> = col(4)?.extract().map_err(protocol)?;
    let lanes: Vec<String> = col(5)?.extract().map_err(protocol)?;
    let lane_pos: Vec<f64> = col(6)?.extract().map_err(protocol)?;
    let lateral: Vec<f64> = col(7)?.extract().map_err(protocol)?;
    let route_index: Vec<i32> = col(8)?.extract().map_err(protocol)?;
    let next_tls: Option<Vec<NextTls>> = col(9)?.extract().map_err(protocol)?;

    out.vehicles.clear();
    out.vehicles.reserve(ids.len());
    for (i, id) in ids.into_iter().enumerate() {
        let (x, y) = positions.as_ref().map_or((f64::NAN, f64::NAN), |p| p[i]);
        let next_signal = next_tls.as_ref().and_then(|n| n[i].clone()).map(
            |(tls_id, link_index, distance, state)| NextSignal {
                tls_id,
                link_index,
                distance,
                state: state.chars().next().unwrap_or('O'),
            },
        );
        out.vehicles.push(VehicleState {
            id: VehicleId::new(id),
            x,
            y,
            heading_deg: angles.as_ref().map_or(f64::NAN, |a| a[i]),
            speed: speeds[i],
            accel: accels[i],
            lane: LaneId::new(lanes[i].clone()),
            lane_pos: lane_pos[i],
            lateral_offset: lateral[i],
            route_index: route_index[i],
            next_signal,
        });
    }

    let departed: Vec<(String, String, f64, Vec<String>)> = item(2)?.extract().map_err(protocol)?;
    out.departed = departed
        .into_iter()
        .map(|(id, type_id, length, route)| DepartedVehicle {
            id: VehicleId::new(id),
            type_id,
            length,
            route,
        })
        .collect();
    let arrived: Vec<String> = item(3)?.extract().map_err(protocol)?;
    out.arrived = arrived.into_iter().map(VehicleId::new).collect();
    let signals: Vec<(String, String)> = item(4)?.extract().map_err(protocol)?;
    out.signals = signals
        .into_iter()
        .map(|(tls_id, state)| SignalState { tls_id, state })
        .collect();
    out.collisions = item(5)?.extract().map_err(protocol)?;
    out.teleports = item(6)?.extract().map_err(protocol)?;
    let pending: i64 = item(7)?.extract().map_err(protocol)?;
    Ok(pending > 0)
}
