//! The nonlinear Pendubot model (1), declared once in the controller core
//! ([`adrc::model`]) and integrated here.

pub use adrc::model::{Friction, Pendubot, State};
