// diabench's native state reader: the per-step read of `diabench_bridge.read()`, done in
// C++ against the very libsumo that the embedded Python loaded.
//
// Why: through Python each libsumo getter costs ~0.25 us, and the read makes nine of them
// per vehicle (issue 15, target 1: state read <= 0.6 us per vehicle-step). The getters
// themselves cost ~60 ns in C++.
//
// How: the libsumo wheel's `_libsumo.so` is SUMO linked statically into one Python
// extension, and it exports libsumo's C++ API (`libsumo::Vehicle::getSpeed`, ...). We do
// not link against it (the wheel's separate `libsumocpp.so` would be a *second* SUMO with
// no simulation loaded); we look the functions up in the already-loaded library with
// dlopen(RTLD_NOLOAD) + dlsym, so every call reaches the simulation Python started. The
// function pointer types come from the wheel's own headers (decltype), so a signature
// change fails the build; a missing symbol fails `diabench_reader_open`, and the bridge
// then reads through Python as before.
//
// The read is serialised into one little-endian byte buffer (layout: `read_step` below,
// decoded by `native.rs`), valid until the next call. Single-threaded, like libsumo.

#include <dlfcn.h>

#include <cstdint>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include <libsumo/Simulation.h>
#include <libsumo/TrafficLight.h>
#include <libsumo/Vehicle.h>

namespace {

namespace L = libsumo;

// The libsumo functions the read calls, resolved by their (Itanium C++ ABI) names.
#define STR "RKNSt7__cxx1112basic_stringIcSt11char_traitsIcESaIcEEE"
#define API(X)                                                                             \
    X(vehicle_ids, L::Vehicle::getIDList, "_ZN7libsumo7Vehicle9getIDListB5cxx11Ev")        \
    X(position, L::Vehicle::getPosition, "_ZN7libsumo7Vehicle11getPositionE" STR "b")      \
    X(angle, L::Vehicle::getAngle, "_ZN7libsumo7Vehicle8getAngleE" STR)                    \
    X(speed, L::Vehicle::getSpeed, "_ZN7libsumo7Vehicle8getSpeedE" STR)                    \
    X(acceleration, L::Vehicle::getAcceleration, "_ZN7libsumo7Vehicle15getAccelerationE" STR) \
    X(lane, L::Vehicle::getLaneID, "_ZN7libsumo7Vehicle9getLaneIDE" STR)                   \
    X(lane_position, L::Vehicle::getLanePosition, "_ZN7libsumo7Vehicle15getLanePositionE" STR) \
    X(lateral, L::Vehicle::getLateralLanePosition,                                         \
      "_ZN7libsumo7Vehicle22getLateralLanePositionE" STR)                                  \
    X(route_index, L::Vehicle::getRouteIndex, "_ZN7libsumo7Vehicle13getRouteIndexE" STR)   \
    X(next_tls, L::Vehicle::getNextTLS, "_ZN7libsumo7Vehicle10getNextTLSE" STR)            \
    X(route, L::Vehicle::getRoute, "_ZN7libsumo7Vehicle8getRouteE" STR)                    \
    X(type_id, L::Vehicle::getTypeID, "_ZN7libsumo7Vehicle9getTypeIDE" STR)                \
    X(length, L::Vehicle::getLength, "_ZN7libsumo7Vehicle9getLengthE" STR)                 \
    X(time, L::Simulation::getTime, "_ZN7libsumo10Simulation7getTimeEv")                   \
    X(departed, L::Simulation::getDepartedIDList,                                          \
      "_ZN7libsumo10Simulation17getDepartedIDListB5cxx11Ev")                               \
    X(arrived, L::Simulation::getArrivedIDList,                                            \
      "_ZN7libsumo10Simulation16getArrivedIDListB5cxx11Ev")                                \
    X(colliding, L::Simulation::getCollidingVehiclesNumber,                                \
      "_ZN7libsumo10Simulation26getCollidingVehiclesNumberEv")                             \
    X(teleports, L::Simulation::getStartingTeleportNumber,                                 \
      "_ZN7libsumo10Simulation25getStartingTeleportNumberEv")                              \
    X(pending, L::Simulation::getMinExpectedNumber,                                        \
      "_ZN7libsumo10Simulation20getMinExpectedNumberEv")                                   \
    X(tls_ids, L::TrafficLight::getIDList, "_ZN7libsumo12TrafficLight9getIDListB5cxx11Ev") \
    X(tls_state, L::TrafficLight::getRedYellowGreenState,                                  \
      "_ZN7libsumo12TrafficLight22getRedYellowGreenStateE" STR)

struct Api {
#define FIELD(name, function, symbol) decltype(&function) name = nullptr;
    API(FIELD)
#undef FIELD
};

// libsumo's simulation control, for a session that starts SUMO without Python: importing
// the `libsumo` Python package costs ~0.3 s a process (traci, sumolib, numpy,
// importlib.metadata, and `_libsumo.so` loaded with every relocation at once), more than
// a whole plain `sumo` run of a generated scene (issue 31).
#define SIM_API(X)                                                                         \
    X(start, L::Simulation::start,                                                         \
      "_ZN7libsumo10Simulation5startERKSt6vectorINSt7__cxx1112basic_stringIcSt11char_"      \
      "traitsIcESaIcEEESaIS7_EEiiRKS7_bSD_bPv")                                            \
    X(step, L::Simulation::step, "_ZN7libsumo10Simulation4stepEd")                         \
    X(close, L::Simulation::close, "_ZN7libsumo10Simulation5closeE" STR)

struct SimApi {
#define FIELD(name, function, symbol) decltype(&function) name = nullptr;
    SIM_API(FIELD)
#undef FIELD
};

Api api;
SimApi sim;
bool sim_opened = false;
bool opened = false;
std::vector<std::string> signals;  // traffic-light ids, read once per simulation
std::vector<unsigned char> buffer;
std::string last_error;
std::string last_kind;  // "TraCIException" for libsumo's own errors, as Python names them

void put_bytes(const void* data, std::size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    buffer.insert(buffer.end(), p, p + n);
}
void put_f64(double v) { put_bytes(&v, sizeof v); }
void put_i32(std::int32_t v) { put_bytes(&v, sizeof v); }
void put_u32(std::uint32_t v) { put_bytes(&v, sizeof v); }
void put_u8(unsigned char v) { buffer.push_back(v); }
void put_str(const std::string& s) {
    put_u32(static_cast<std::uint32_t>(s.size()));
    put_bytes(s.data(), s.size());
}
void put_strs(const std::vector<std::string>& list) {
    put_u32(static_cast<std::uint32_t>(list.size()));
    for (const auto& s : list) put_str(s);
}

// Bits of `fields`: which optional per-vehicle values the read includes.
constexpr int POSE = 1;         // x, y, angle
constexpr int NEXT_SIGNAL = 2;  // the first next-TLS entry (only in nets with signals)

// One step's state, in the order of `diabench_bridge.read()`. Per vehicle: id, [x, y,
// angle], speed, acceleration, lane, lane position, lateral offset, route index, [a flag
// byte, then the first next-TLS entry if there is one].
void read_step(int fields) {
    buffer.clear();
    const bool pose = (fields & POSE) != 0;
    const bool next_signal = (fields & NEXT_SIGNAL) != 0 && !signals.empty();
    put_f64(api.time());
    const auto ids = api.vehicle_ids();
    put_u32(static_cast<std::uint32_t>(ids.size()));
    put_u8(pose ? 1 : 0);
    put_u8(next_signal ? 1 : 0);
    for (const auto& v : ids) {
        put_str(v);
        if (pose) {
            const auto p = api.position(v, false);
            put_f64(p.x);
            put_f64(p.y);
            put_f64(api.angle(v));
        }
        put_f64(api.speed(v));
        put_f64(api.acceleration(v));
        put_str(api.lane(v));
        put_f64(api.lane_position(v));
        put_f64(api.lateral(v));
        put_i32(api.route_index(v));
        if (next_signal) {
            const auto next = api.next_tls(v);
            put_u8(next.empty() ? 0 : 1);
            if (!next.empty()) {
                put_str(next[0].id);
                put_i32(next[0].tlIndex);
                put_f64(next[0].dist);
                put_u8(static_cast<unsigned char>(next[0].state));
            }
        }
    }
    const auto departed = api.departed();
    put_u32(static_cast<std::uint32_t>(departed.size()));
    for (const auto& v : departed) {
        put_str(v);
        put_str(api.type_id(v));
        put_f64(api.length(v));
        put_strs(api.route(v));
    }
    put_strs(api.arrived());
    put_u32(static_cast<std::uint32_t>(signals.size()));
    for (const auto& t : signals) {
        put_str(t);
        put_str(api.tls_state(t));
    }
    put_i32(api.colliding());
    put_i32(api.teleports());
    put_i32(api.pending());
}

int fail(const char* what) {
    last_error = what;
    last_kind = "libsumo error";
    return 1;
}

int fail_traci(const char* what) {
    fail(what);
    last_kind = "TraCIException";
    return 1;
}

// After a failed start libsumo may be half-loaded: close it so that the next start
// begins clean (errors from that close carry no news), as the Python bridge does.
void close_quietly() {
    try {
        sim.close("Libsumo requested termination.");
    } catch (...) {
    }
}

// Runs `body` (0 on success), turning a C++ exception into a failure with its message
// (libsumo's own as a TraCIException); `after_failure` then runs, if given.
template <typename Body>
int guarded(Body body, void (*after_failure)() = nullptr) {
    try {
        return body();
    } catch (const L::TraCIException& e) {
        fail_traci(e.what());
    } catch (const std::exception& e) {
        fail(e.what());
    } catch (...) {
        fail("unknown C++ exception");
    }
    if (after_failure != nullptr) after_failure();
    return 1;
}

void* open_library(const char* path, int flags) {
    void* handle = dlopen(path, flags);
    if (handle == nullptr) {
        const char* why = dlerror();
        fail(why ? why : "dlopen failed");
    }
    return handle;
}

// Looks one function up in `handle` into `table.name`; a missing one fails the open.
#define RESOLVE_INTO(table, name, symbol)                                          \
    table.name = reinterpret_cast<decltype(table.name)>(dlsym(handle, symbol));    \
    if (table.name == nullptr) return fail("libsumo does not export " symbol);
#define RESOLVE_API(name, function, symbol) RESOLVE_INTO(api, name, symbol)
#define RESOLVE_SIM(name, function, symbol) RESOLVE_INTO(sim, name, symbol)

}  // namespace

extern "C" {

// Resolves the API in the loaded `_libsumo.so` at `path`. 0 on success; otherwise the
// reason is in `diabench_reader_error`.
int diabench_reader_open(const char* path) {
    opened = false;
    void* handle = open_library(path, RTLD_NOW | RTLD_NOLOAD);
    if (handle == nullptr) return 1;
    API(RESOLVE_API)
    opened = true;
    return 0;
}

// Call after each simulation start: the traffic lights are fixed per simulation.
int diabench_reader_start() {
    if (!opened) return fail("the reader is not open");
    return guarded([] {
        signals = api.tls_ids();
        return 0;
    });
}

// Reads the state after a step into the buffer, with the optional values in `fields`
// (POSE | NEXT_SIGNAL). 0 on success (then `*data`, `*len` hold the buffer).
int diabench_reader_read(int fields, const unsigned char** data, std::size_t* len) {
    if (!opened) return fail("the reader is not open");
    return guarded([&] {
        read_step(fields);
        *data = buffer.data();
        *len = buffer.size();
        return 0;
    });
}

// Loads `_libsumo.so` at `path` itself (lazy binding: only what is called is resolved)
// and resolves the simulation control and the reader's API in it. After this, Python's
// `import libsumo` of the same file gets this very library, so queries made through
// Python see the simulation started here. 0 on success.
int diabench_sim_open(const char* path) {
    sim_opened = false;
    void* handle = open_library(path, RTLD_LAZY | RTLD_LOCAL);
    if (handle == nullptr) return 1;
    SIM_API(RESOLVE_SIM)
    if (diabench_reader_open(path) != 0) return 1;
    sim_opened = true;
    return 0;
}

// Starts SUMO with `argc` arguments (argv[0], the program name, is ignored as by
// `libsumo.start`), with libsumo's own defaults for the rest, as `libsumo.start(cmd)`
// passes them; then binds the reader to the new simulation. 0 on success.
int diabench_sim_start(const char* const* argv, int argc) {
    if (!sim_opened) return fail("libsumo is not open");
    const int started = guarded(
        [&] {
            const std::vector<std::string> cmd(argv, argv + argc);
            sim.start(cmd, -1, L::DEFAULT_NUM_RETRIES, "default", false, "", true, nullptr);
            return 0;
        },
        close_quietly);
    return started != 0 ? started : diabench_reader_start();
}

// One simulation step (`simulationStep()`). 0 on success.
int diabench_sim_step() {
    if (!sim_opened) return fail("libsumo is not open");
    return guarded([] {
        sim.step(0.);
        return 0;
    });
}

// Ends the simulation (`libsumo.close()`). 0 on success.
int diabench_sim_close() {
    if (!sim_opened) return fail("libsumo is not open");
    return guarded([] {
        sim.close("Libsumo requested termination.");
        return 0;
    });
}

// The last failure's message (valid until the next call).
const char* diabench_reader_error() { return last_error.c_str(); }

// The last failure's kind: "TraCIException" (libsumo's own error) or "libsumo error".
const char* diabench_reader_error_kind() { return last_kind.c_str(); }

}  // extern "C"
