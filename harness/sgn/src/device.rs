//! The compute device, chosen once at the edge by name (`diabench train --device`, and
//! the CPU every loaded model runs on).

use burn::prelude::Device;

/// A device name this build has no backend for.
#[derive(Debug, thiserror::Error)]
#[error(
    "device `{0}` is not available in this build (only `flex`, the CPU): burn 0.22's CUDA backend build-depends on cubecl-llvm, whose build script downloads an LLVM bundle from outside the package registries, which this project's builds do not use"
)]
pub struct UnknownDevice(pub String);

/// The device called `name`: `flex` (or `cpu`), burn's CPU backend, the only one built.
pub fn device(name: &str) -> Result<Device, UnknownDevice> {
    match name {
        "flex" | "cpu" => Ok(Device::flex()),
        other => Err(UnknownDevice(other.to_owned())),
    }
}
