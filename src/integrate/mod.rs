//! Fixed-step integration.

mod rk4;

pub use rk4::{OdeSystem, Rk4};
pub(crate) use rk4::{copy_small, extend_small, fixed_len, fixed_len_mut};
