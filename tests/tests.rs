//! Integration tests, compiled as one binary.

mod common;
mod model;
