//! Helpers shared by the integration tests (see main.rs for the table of contents).

pub mod support;
