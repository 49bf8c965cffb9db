//! Fixed-step integration.

mod rk4;

pub use rk4::{OdeSystem, Rk4};
