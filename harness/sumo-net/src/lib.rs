//! sumo-net: a pure-Rust reader for SUMO `.net.xml` and `.net.xml.gz` networks (and the
//! inputs a `.sumocfg` names).
//!
//! It keeps what the harness needs for reference paths and regulation: lanes with their
//! shapes and lengths, internal lanes, connections with their `via` chains and link index
//! order, the `<request>` foes/response bit strings (stored un-reversed), junction types,
//! traffic-light programs and roundabouts. libsumo exposes none of the junction logic, so
//! this parser is the only source of the static structure (notes: sumo-1.28.md §2).
//!
//! Glossary:
//! - **link**: a connection from a normal incoming lane through a junction; its *link index*
//!   is its position in the junction's request table.
//! - **via chain**: the internal lanes a link drives through (`from → via → via … → to`).
//! - **foes / response**: link i conflicts with / must yield to link j.

mod config;
mod error;
mod model;
mod parse;
mod summary;

pub use config::SumoConfig;
pub use error::NetError;
pub use model::{
    Connection, Edge, EdgeFunction, Junction, Lane, Location, Net, Phase, Point2, Request,
    Roundabout, TlLogic,
};
pub use summary::NetSummary;

/// Every `.net.xml` and `.net.xml.gz` under `dir` (recursively), sorted; unreadable
/// folders are skipped (`diabench bench-map` searches SUMO's own shipped nets).
pub fn net_files_under(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d)
            .into_iter()
            .flatten()
            .filter_map(Result::ok)
        {
            let p = entry.path();
            let name = p.to_string_lossy();
            if p.is_dir() {
                stack.push(p);
            } else if name.ends_with(".net.xml") || name.ends_with(".net.xml.gz") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}
