//! Moved: the `.npz` writer is `samples::npz`, in the crate that owns the samples. This
//! empty module only keeps `mod npz;` in main.rs compiling until main.rs drops it.
