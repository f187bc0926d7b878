//! The FMI 2.0 Co-Simulation state machine (FMI 2.0.4, section 4.2.4) as one table:
//! for every function, the states it may be called in.

use serde::{Deserialize, Serialize};

/// The states of a Co-Simulation slave (those an instance can be in; "start and
/// end" is the absence of an instance and "step in progress" never happens, as
/// fmi2DoStep always completes before it returns).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u16)]
pub enum FmuState {
    /// After fmi2Instantiate or fmi2Reset.
    Instantiated = 1 << 0,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    InitializationMode = 1 << 1,
    /// Ready for fmi2DoStep.
    StepComplete = 1 << 2,
    /// A step failed (not used: a failed step is an error here).
    StepFailed = 1 << 3,
    /// A step was cancelled (not used: steps are synchronous).
    StepCanceled = 1 << 4,
    /// After fmi2Terminate.
    Terminated = 1 << 5,
    /// After any function returned fmi2Error.
    Error = 1 << 6,
    /// After a fatal error (a panic inside the FMU).
    Fatal = 1 << 7,
}

const INSTANTIATED: u16 = FmuState::Instantiated as u16;
const INIT: u16 = FmuState::InitializationMode as u16;
const STEP_COMPLETE: u16 = FmuState::StepComplete as u16;
const STEP_FAILED: u16 = FmuState::StepFailed as u16;
const STEP_CANCELED: u16 = FmuState::StepCanceled as u16;
const TERMINATED: u16 = FmuState::Terminated as u16;
const ERROR: u16 = FmuState::Error as u16;
const FATAL: u16 = FmuState::Fatal as u16;

/// Every state an instance can be in except fatal.
const ANY_BUT_FATAL: u16 =
    INSTANTIATED | INIT | STEP_COMPLETE | STEP_FAILED | STEP_CANCELED | TERMINATED | ERROR;
/// States where values can be read.
const READABLE: u16 = INIT | STEP_COMPLETE | STEP_FAILED | STEP_CANCELED | TERMINATED | ERROR;
/// States where values can be written.
const WRITABLE: u16 = INSTANTIATED | INIT | STEP_COMPLETE;
/// States of the status inquiries.
const STATUS: u16 = STEP_COMPLETE | STEP_FAILED | STEP_CANCELED | TERMINATED;

/// Defines [`Function`] from one table, `Name => states`: the variant, its place
/// in [`Function::ALL`], its C name (`fmi2` + `Name`) and the states it may be
/// called in ([`Function::mask`]).
macro_rules! fmi2_functions {
    ($($name:ident => $mask:expr,)*) => {
        /// The fmi2 functions that take an instance.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[allow(missing_docs)]
        pub enum Function {
            $($name,)*
        }

        impl Function {
            /// Every function that takes an instance, in the order of the FMI 2.0 headers.
            pub const ALL: [Function; [$(stringify!($name)),*].len()] = [$(Function::$name),*];

            /// The C name, e.g. `fmi2DoStep`.
            pub fn name(self) -> &'static str {
                match self {
                    $(Function::$name => concat!("fmi2", stringify!($name)),)*
                }
            }

            /// The set of states (a bit mask of [`FmuState`]) the function may be called in.
            #[inline]
            pub fn mask(self) -> u16 {
                match self {
                    $(Function::$name => $mask,)*
                }
            }
        }
    };
}

fmi2_functions! {
    SetDebugLogging => ANY_BUT_FATAL,
    FreeInstance => ANY_BUT_FATAL,
    SetupExperiment => INSTANTIATED,
    EnterInitializationMode => INSTANTIATED,
    ExitInitializationMode => INIT,
    Terminate => STEP_COMPLETE | STEP_FAILED,
    Reset => ANY_BUT_FATAL,
    GetReal => READABLE,
    GetInteger => READABLE,
    GetBoolean => READABLE,
    GetString => READABLE,
    SetReal => WRITABLE,
    SetInteger => WRITABLE,
    SetBoolean => WRITABLE,
    SetString => WRITABLE,
    GetFMUstate => ANY_BUT_FATAL,
    SetFMUstate => ANY_BUT_FATAL,
    FreeFMUstate => ANY_BUT_FATAL,
    SerializedFMUstateSize => ANY_BUT_FATAL,
    SerializeFMUstate => ANY_BUT_FATAL,
    DeSerializeFMUstate => ANY_BUT_FATAL,
    GetDirectionalDerivative => READABLE,
    SetRealInputDerivatives => WRITABLE,
    GetRealOutputDerivatives => STEP_COMPLETE | STEP_FAILED | STEP_CANCELED | TERMINATED | ERROR,
    DoStep => STEP_COMPLETE,
    // Only while a step is in progress, which never happens here.
    CancelStep => 0,
    GetStatus => STATUS,
    GetRealStatus => STATUS,
    GetIntegerStatus => STATUS,
    GetBooleanStatus => STATUS,
    GetStringStatus => STATUS,
}

impl Function {
    /// Whether the function may be called in `state`.
    #[inline]
    pub fn allowed_in(self, state: FmuState) -> bool {
        self.mask() & state as u16 != 0
    }
}

/// The paragraph of documentation/index.html on state Error, generated from the
/// table above so that it says exactly what the guard does.
pub fn error_state_documentation() -> String {
    let allowed: Vec<String> = Function::ALL
        .iter()
        .filter(|f| f.allowed_in(FmuState::Error))
        .map(|f| format!("<code>{}</code>", f.name()))
        .collect();
    format!(
        "<h2>After an error</h2>\n<p>After any function returned <code>fmi2Error</code> the instance is in state \
         Error (FMI 2.0's state table): only {} are allowed. Any other call returns <code>fmi2Error</code> \
         and logs \"illegal call sequence\" with the function's name; <code>fmi2Reset</code> (or \
         <code>fmi2SetFMUstate</code> with a state saved before the error) brings the instance back.</p>\n",
        allowed.join(", ")
    )
}

#[allow(dead_code)]
const _FATAL_IS_NEVER_ALLOWED: () = assert!(ANY_BUT_FATAL & FATAL == 0);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_follows_the_standard() {
        use Function::*;
        assert!(DoStep.allowed_in(FmuState::StepComplete));
        assert!(!DoStep.allowed_in(FmuState::Instantiated));
        assert!(!SetupExperiment.allowed_in(FmuState::InitializationMode));
        assert!(GetReal.allowed_in(FmuState::Error));
        assert!(!SetReal.allowed_in(FmuState::Error));
        assert!(Reset.allowed_in(FmuState::Error));
        assert!(!Reset.allowed_in(FmuState::Fatal));
        assert!(!CancelStep.allowed_in(FmuState::StepComplete));
        assert!(SetFMUstate.allowed_in(FmuState::Error));
    }

    #[test]
    fn the_error_paragraph_names_exactly_the_functions_allowed_in_error() {
        let doc = error_state_documentation();
        for f in Function::ALL {
            let named = doc.contains(&format!("<code>{}</code>", f.name()));
            assert_eq!(named, f.allowed_in(FmuState::Error), "{}", f.name());
        }
        assert!(!doc.contains("fmi2DoStep") && !doc.contains("fmi2GetRealStatus"));
    }
}
