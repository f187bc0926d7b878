//! # modeldesc — FMI 2.0 model descriptions from one table
//!
//! An FMU's variables are declared once, as a [`ModelDescription`] holding a table
//! of [`Variable`]s. Everything else derives from it:
//!
//! - [`xml::write`]: `modelDescription.xml` (FMI 2.0 Co-Simulation), with unit
//!   definitions, log categories, the default experiment and a ModelStructure
//!   derived from the table (Outputs with their dependencies, InitialUnknowns);
//! - [`xml::read`]: the read-back used by tests and by FMU importers;
//! - [`html::write`]: `documentation/index.html` with the same table;
//! - [`ModelDescription::guid`]: a GUID that is a hash of the interface, so that
//!   any change to the table changes it.

pub mod html;
pub mod model;
pub mod xml;

pub use model::{
    Bounds, Capabilities, Causality, DefaultExperiment, DescriptionError, Initial, LogCategory,
    ModelDescription, Start, Unit, VarType, Variability, Variable,
};
