//! The native state reader: `native/state_reader.cpp` calls libsumo's C++ getters inside
//! the `_libsumo.so` that the embedded Python loaded, and hands back one byte buffer per
//! step, decoded here into the same [`StepSnapshot`] the Python read gives (tested equal,
//! step by step). About 60 ns a getter against ~250 ns through Python (issue 15).
//!
//! Four C calls, each with its contract stated: with `sgn::fast::wide`'s two calls into
//! AVX-512 functions, the workspace's only `unsafe`.
#![allow(unsafe_code)]

use std::ffi::{CStr, CString, c_char, c_int};

use sim_api::{
    DepartedVehicle, LaneId, NextSignal, SignalState, StepSnapshot, VehicleId, VehicleState,
};

use crate::BridgeError;
use crate::options::StateFields;

#[cfg(not(diabench_no_native_reader))]
unsafe extern "C" {
    fn diabench_reader_open(path: *const c_char) -> c_int;
    fn diabench_reader_start() -> c_int;
    fn diabench_reader_read(fields: c_int, data: *mut *const u8, len: *mut usize) -> c_int;
    fn diabench_reader_error() -> *const c_char;
    fn diabench_reader_error_kind() -> *const c_char;
    fn diabench_sim_open(path: *const c_char) -> c_int;
    fn diabench_sim_start(argv: *const *const c_char, argc: c_int) -> c_int;
    fn diabench_sim_step() -> c_int;
    fn diabench_sim_close() -> c_int;
}

/// Stand-ins when the build had no C++ compiler (see build.rs): opening fails, saying so.
#[cfg(diabench_no_native_reader)]
mod absent {
    use std::ffi::{c_char, c_int};

    pub(super) unsafe fn diabench_reader_open(_: *const c_char) -> c_int {
        1
    }
    pub(super) unsafe fn diabench_reader_start() -> c_int {
        1
    }
    pub(super) unsafe fn diabench_reader_read(_: c_int, _: *mut *const u8, _: *mut usize) -> c_int {
        1
    }
    pub(super) unsafe fn diabench_reader_error() -> *const c_char {
        c"diabench was built without a C++ compiler, so without the native state reader".as_ptr()
    }
    pub(super) unsafe fn diabench_reader_error_kind() -> *const c_char {
        c"libsumo error".as_ptr()
    }
    pub(super) unsafe fn diabench_sim_open(_: *const c_char) -> c_int {
        1
    }
    pub(super) unsafe fn diabench_sim_start(_: *const *const c_char, _: c_int) -> c_int {
        1
    }
    pub(super) unsafe fn diabench_sim_step() -> c_int {
        1
    }
    pub(super) unsafe fn diabench_sim_close() -> c_int {
        1
    }
}
#[cfg(diabench_no_native_reader)]
use absent::*;

// Bits of `fields`, as in state_reader.cpp.
const POSE: c_int = 1;
const NEXT_SIGNAL: c_int = 2;

/// The reader, bound to the running simulation. Not `Send`: libsumo is single-threaded.
#[derive(Debug)]
pub struct NativeReader {
    fields: c_int,
    _not_send: std::marker::PhantomData<*const ()>,
}

impl NativeReader {
    /// Binds to the loaded `_libsumo.so` at `libsumo_path` for a simulation that has just
    /// started. Fails (and the bridge reads through Python) if that library does not
    /// export the API the reader was built against.
    pub fn open(libsumo_path: &str, fields: StateFields) -> Result<Self, String> {
        let path = CString::new(libsumo_path).map_err(|e| e.to_string())?;
        // SAFETY: both functions only read the NUL-terminated path and libsumo's state.
        unsafe {
            if diabench_reader_open(path.as_ptr()) != 0 || diabench_reader_start() != 0 {
                return Err(last_error());
            }
        }
        Ok(Self::bound(fields))
    }

    /// The reader of a simulation [`NativeSim::start`] began (which bound it).
    fn bound(fields: StateFields) -> Self {
        Self {
            fields: field_bits(fields),
            _not_send: std::marker::PhantomData,
        }
    }

    /// Reads the state after a step into `out` (reusing its buffers). Returns whether
    /// vehicles are still running or pending.
    pub fn read(&self, out: &mut StepSnapshot) -> Result<bool, BridgeError> {
        let mut data: *const u8 = std::ptr::null();
        let mut len = 0usize;
        // SAFETY: on success the C++ side points `data` at `len` bytes it owns, which stay
        // valid and unchanged until the next call into the reader; we copy out of them
        // before returning.
        let bytes = unsafe {
            if diabench_reader_read(self.fields, &mut data, &mut len) != 0 {
                return Err(BridgeError::Sumo {
                    call: "read",
                    kind: "libsumo error".into(),
                    message: last_error(),
                });
            }
            std::slice::from_raw_parts(data, len)
        };
        decode(bytes, out).map_err(|message| BridgeError::Protocol {
            call: "read",
            message,
        })
    }
}

fn field_bits(fields: StateFields) -> c_int {
    let mut bits = 0;
    if fields.pose {
        bits |= POSE;
    }
    if fields.next_signal {
        bits |= NEXT_SIGNAL;
    }
    bits
}

/// libsumo loaded and driven from Rust — start, step, close — with no Python: a session
/// that reads natively needs none, and importing the `libsumo` Python package costs
/// ~0.3 s a process (state_reader.cpp, `diabench_sim_open`). Queries that only the
/// Python bridge makes (`vehicle_route`, the oracle's) import it on first use and reach
/// this same library, so the same simulation.
#[derive(Debug)]
pub struct NativeSim {
    _not_send: std::marker::PhantomData<*const ()>,
}

impl NativeSim {
    /// Loads `_libsumo.so` at `libsumo_path` and resolves what it drives and reads.
    /// Fails (and the session goes through Python) where the library lacks that API.
    pub fn open(libsumo_path: &std::path::Path) -> Result<Self, String> {
        let path =
            CString::new(libsumo_path.to_string_lossy().as_bytes()).map_err(|e| e.to_string())?;
        // SAFETY: reads the NUL-terminated path; loads the library and looks up symbols.
        if unsafe { diabench_sim_open(path.as_ptr()) } != 0 {
            return Err(last_error());
        }
        Ok(Self {
            _not_send: std::marker::PhantomData,
        })
    }

    /// Starts SUMO with `args` (argv[0] ignored), and binds a reader of `fields` to it.
    pub fn start(&self, args: &[String], fields: StateFields) -> Result<NativeReader, BridgeError> {
        let owned: Vec<CString> = args
            .iter()
            .map(|a| CString::new(a.as_bytes()))
            .collect::<Result<_, _>>()
            .map_err(|e| BridgeError::BadOption {
                option: "SUMO argument",
                message: e.to_string(),
            })?;
        let argv: Vec<*const c_char> = owned.iter().map(|a| a.as_ptr()).collect();
        let argc = c_int::try_from(argv.len()).map_err(|e| BridgeError::BadOption {
            option: "SUMO argument",
            message: e.to_string(),
        })?;
        // SAFETY: `argv` holds `argc` NUL-terminated strings that outlive the call; the
        // C++ side copies them.
        check("start", unsafe { diabench_sim_start(argv.as_ptr(), argc) })?;
        Ok(NativeReader::bound(fields))
    }

    /// One simulation step.
    pub fn step(&self) -> Result<(), BridgeError> {
        // SAFETY: no arguments; libsumo's state is only touched from this thread.
        check("simulationStep", unsafe { diabench_sim_step() })
    }

    /// Ends the simulation.
    pub fn close(&self) -> Result<(), BridgeError> {
        // SAFETY: as for `step`.
        check("close", unsafe { diabench_sim_close() })
    }
}

/// A C++ call's status as a typed SUMO error (libsumo's `TraCIException`s by that
/// name, as the Python bridge reports them).
fn check(call: &'static str, status: c_int) -> Result<(), BridgeError> {
    if status == 0 {
        return Ok(());
    }
    // SAFETY: the C++ side returns a NUL-terminated string it owns.
    let kind = unsafe { CStr::from_ptr(diabench_reader_error_kind()) }
        .to_string_lossy()
        .into_owned();
    Err(BridgeError::Sumo {
        call,
        kind,
        message: last_error(),
    })
}

fn last_error() -> String {
    // SAFETY: the C++ side returns a NUL-terminated string it owns.
    unsafe { CStr::from_ptr(diabench_reader_error()) }
        .to_string_lossy()
        .into_owned()
}

/// A cursor over the reader's buffer (layout: `read_step` in state_reader.cpp).
struct Cursor<'a> {
    bytes: &'a [u8],
}

impl<'a> Cursor<'a> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let (head, rest) = self
            .bytes
            .split_first_chunk::<N>()
            .ok_or("the native read ended early")?;
        self.bytes = rest;
        Ok(*head)
    }
    fn f64(&mut self) -> Result<f64, String> {
        self.take().map(f64::from_le_bytes)
    }
    fn i32(&mut self) -> Result<i32, String> {
        self.take().map(i32::from_le_bytes)
    }
    fn u32(&mut self) -> Result<u32, String> {
        self.take().map(u32::from_le_bytes)
    }
    fn len(&mut self) -> Result<usize, String> {
        self.u32().map(|n| n as usize)
    }
    fn flag(&mut self) -> Result<bool, String> {
        self.take::<1>().map(|[b]| b != 0)
    }
    fn str(&mut self) -> Result<&'a str, String> {
        let n = self.len()?;
        if self.bytes.len() < n {
            return Err("the native read ended inside a string".into());
        }
        let (head, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        std::str::from_utf8(head).map_err(|e| format!("an id is not UTF-8: {e}"))
    }
    fn strings(&mut self) -> Result<Vec<String>, String> {
        (0..self.len()?)
            .map(|_| self.str().map(str::to_string))
            .collect()
    }
}

fn decode(bytes: &[u8], out: &mut StepSnapshot) -> Result<bool, String> {
    let mut c = Cursor { bytes };
    out.time = c.f64()?;
    let vehicles = c.len()?;
    let (pose, next_signal) = (c.flag()?, c.flag()?);
    out.vehicles.clear();
    out.vehicles.reserve(vehicles);
    for _ in 0..vehicles {
        let id = VehicleId::new(c.str()?);
        let (x, y, heading_deg) = if pose {
            (c.f64()?, c.f64()?, c.f64()?)
        } else {
            (f64::NAN, f64::NAN, f64::NAN)
        };
        let (speed, accel) = (c.f64()?, c.f64()?);
        let lane = LaneId::new(c.str()?);
        let (lane_pos, lateral_offset, route_index) = (c.f64()?, c.f64()?, c.i32()?);
        let next_signal = if next_signal && c.flag()? {
            Some(NextSignal {
                tls_id: c.str()?.to_string(),
                link_index: c.i32()?,
                distance: c.f64()?,
                state: char::from(c.take::<1>()?[0]),
            })
        } else {
            None
        };
        out.vehicles.push(VehicleState {
            id,
            x,
            y,
            heading_deg,
            speed,
            accel,
            lane,
            lane_pos,
            lateral_offset,
            route_index,
            next_signal,
        });
    }
    out.departed = (0..c.len()?)
        .map(|_| {
            Ok(DepartedVehicle {
                id: VehicleId::new(c.str()?),
                type_id: c.str()?.to_string(),
                length: c.f64()?,
                route: c.strings()?,
            })
        })
        .collect::<Result<_, String>>()?;
    out.arrived = c.strings()?.into_iter().map(VehicleId::new).collect();
    out.signals = (0..c.len()?)
        .map(|_| {
            Ok(SignalState {
                tls_id: c.str()?.to_string(),
                state: c.str()?.to_string(),
            })
        })
        .collect::<Result<_, String>>()?;
    out.collisions = u32::try_from(c.i32()?).map_err(|e| e.to_string())?;
    out.teleports = u32::try_from(c.i32()?).map_err(|e| e.to_string())?;
    let pending = c.i32()?;
    if !c.bytes.is_empty() {
        return Err(format!(
            "{} bytes left over after the native read",
            c.bytes.len()
        ));
    }
    Ok(pending > 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A library that is not loaded (or lacks the API) is refused with the loader's
    /// reason, and the bridge then reads through Python (`SumoSession::state_reader`).
    #[test]
    fn a_library_that_is_not_loaded_is_refused_with_the_reason() {
        let err = NativeReader::open("/nonexistent/_libsumo.so", StateFields::ALL)
            .expect_err("nothing is loaded at that path");
        assert!(err.contains("/nonexistent/_libsumo.so"), "{err}");
    }

    #[test]
    fn a_truncated_buffer_is_a_protocol_error_not_a_panic() {
        let mut out = StepSnapshot::default();
        // time, then a vehicle count of 3 with nothing after it.
        let mut bytes = 1.5f64.to_le_bytes().to_vec();
        bytes.extend(3u32.to_le_bytes());
        let err = decode(&bytes, &mut out).expect_err("truncated");
        assert!(err.contains("ended early"), "{err}");
    }

    #[test]
    fn an_empty_step_decodes() {
        let mut bytes = 2.0f64.to_le_bytes().to_vec();
        bytes.extend(0u32.to_le_bytes()); // vehicles
        bytes.extend([1, 0]); // pose, next signal
        bytes.extend(0u32.to_le_bytes()); // departed
        bytes.extend(0u32.to_le_bytes()); // arrived
        bytes.extend(0u32.to_le_bytes()); // signals
        for n in [0i32, 0, 4] {
            bytes.extend(n.to_le_bytes()); // collisions, teleports, pending
        }
        let mut out = StepSnapshot::default();
        assert!(decode(&bytes, &mut out).expect("decodes"), "4 pending");
        assert_eq!(out.time, 2.0);
        assert!(out.vehicles.is_empty());
    }
}
