//! Shared helpers live in support.rs.
