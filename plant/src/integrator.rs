//! Classical fourth-order Runge–Kutta with fixed sub-steps inside each sample,
//! the input held over the sample (zero-order hold). The integrator is declared
//! with the model ([`adrc::model::rk4`]), so that the plant and the controller's
//! planner (`adrc::preview::plan`) step the same equations the same way.

pub use adrc::model::rk4;
