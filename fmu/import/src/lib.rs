//! # fmu-import — the importer: drive an FMI 2.0 Co-Simulation FMU through its C ABI
//!
//! [`Fmu::load`] opens a `.fmu` (unpacked into a temporary directory) or a bare
//! shared library, reads its modelDescription.xml, and loads the fmi2 functions
//! with libloading into fmi-sys' `Fmi2Binding`. [`Instance`] wraps one instance:
//! each call returns `Ok` for fmi2OK/fmi2Warning and an error carrying the
//! status and the messages the FMU logged otherwise. With the feature `lockstep`,
//! `ControllerFmu` makes a controller FMU a `lockstep::ControllerLink`, for
//! `pendubot run --controller fmu`.
//!
//! ```no_run
//! let fmu = fmu_import::Fmu::load("target/fmu/PendubotADRC.fmu").unwrap();
//! let mut c = fmu.instantiate("controller", false).unwrap();
//! c.setup_experiment(0.0, None).unwrap();
//! c.enter_initialization_mode().unwrap();
//! c.exit_initialization_mode().unwrap();
//! let [theta1, theta2, tau1] = ["theta1", "theta2", "tau1"].map(|n| fmu.real_vr(n).unwrap());
//! c.set_real(&[theta1, theta2], &[1.6, 0.0]).unwrap();
//! let mut tau = [0.0];
//! c.get_real(&[tau1], &mut tau).unwrap();
//! c.do_step(0.0, 0.001).unwrap();
//! ```

mod instance;
#[cfg(feature = "lockstep")]
mod link;
mod load;
mod log;

pub use fmi_sys::fmi2;
pub use instance::{CallError, Instance, State, Status};
#[cfg(feature = "lockstep")]
pub use link::ControllerFmu;
pub use load::{library_file_name, unpacked_from_library, write_unpacked, Fmu, LoadError, PLATFORM};
pub use log::LogMessage;
