//! The fmi2 functions, generic over the model. [`crate::export_fmi2!`] exports
//! them under their C names.
//!
//! Every function that takes an instance goes through [`guarded`]: the ONE place
//! that checks the pointer, the state machine ([`Function::allowed_in`]), logs
//! the call, catches panics (fmi2Fatal instead of unwinding into C) and turns a
//! refusal into fmi2Error with a logged reason and the instance in state Error.
//!
//! # Safety
//!
//! All functions here are called by an FMI master through the C ABI and trust it
//! as the FMI 2.0 standard does: an `fmi2Component` is one returned by
//! [`instantiate`] and not yet freed, used from one thread at a time; array
//! arguments point to at least as many elements as their count says; strings
//! are NUL-terminated.

use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use modeldesc::VarType;

use crate::fmi2::{self, fmi2Boolean, fmi2Component, fmi2Real, fmi2Status, fmi2ValueReference};
use crate::instance::Instance;
use crate::logging::Logger;
use crate::model::{Model, ModelError};
use crate::snapshot::{self, Snapshot};
use crate::state::{FmuState, Function};

const OK: fmi2Status = fmi2::fmi2Status_fmi2OK;
const ERROR: fmi2Status = fmi2::fmi2Status_fmi2Error;
const FATAL: fmi2Status = fmi2::fmi2Status_fmi2Fatal;

type Outcome = Result<fmi2Status, ModelError>;

fn refuse(message: impl Into<String>) -> Outcome {
    Err(ModelError(message.into()))
}

/// Runs `body` on the instance behind `c` if `function` may be called in its
/// state. See the module documentation.
///
/// # Safety
/// `c` is NULL or a live instance of `M`.
#[inline]
pub unsafe fn guarded<M: Model>(
    c: fmi2Component,
    function: Function,
    body: impl FnOnce(&mut Instance<M>) -> Outcome,
) -> fmi2Status {
    if c.is_null() {
        return ERROR;
    }
    // SAFETY: the master passes an instance from `instantiate` (module docs).
    let instance = unsafe { &mut *(c as *mut Instance<M>) };
    if !function.allowed_in(instance.state) {
        instance.log_error(&format!(
            "{}: illegal call sequence: not allowed in state {:?}",
            function.name(),
            instance.state
        ));
        if instance.state != FmuState::Fatal {
            instance.state = FmuState::Error;
        }
        return ERROR;
    }
    instance.log_call(|| function.name().to_owned());
    match catch_unwind(AssertUnwindSafe(|| body(&mut *instance))) {
        Ok(Ok(status)) => status,
        Ok(Err(ModelError(message))) => {
            instance.log_error(&format!("{}: {message}", function.name()));
            instance.state = FmuState::Error;
            ERROR
        }
        Err(_) => {
            instance.log_error(&format!(
                "{}: internal error (panic); the instance is lost",
                function.name()
            ));
            instance.state = FmuState::Fatal;
            FATAL
        }
    }
}

/// fmi2GetTypesPlatform: "default", a NUL-terminated constant.
pub fn get_types_platform() -> *const c_char {
    fmi2::fmi2TypesPlatform.as_ptr() as *const c_char
}

/// fmi2GetVersion: "2.0", a NUL-terminated constant.
pub fn get_version() -> *const c_char {
    fmi2::fmi2Version.as_ptr() as *const c_char
}

unsafe fn c_str<'a>(s: fmi2::fmi2String) -> Option<&'a str> {
    if s.is_null() {
        None
    } else {
        // SAFETY: a non-NULL fmi2String is NUL-terminated (module docs).
        unsafe { CStr::from_ptr(s) }.to_str().ok()
    }
}

/// fmi2Instantiate. NULL (with a logged reason where a logger exists) for a
/// missing callbacks struct or logger, a NULL or empty instance name, a type
/// other than Co-Simulation, or a wrong GUID. The resource location is not used
/// (the FMUs have no resources): NULL, empty, `file:/` and `file:///` are all
/// accepted.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn instantiate<M: Model>(
    instance_name: fmi2::fmi2String,
    fmu_type: fmi2::fmi2Type,
    guid: fmi2::fmi2String,
    _resource_location: fmi2::fmi2String,
    functions: *const fmi2::fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    // SAFETY: a non-NULL pointer to the master's callbacks (module docs).
    let Some(functions) = (unsafe { functions.as_ref() }) else {
        return std::ptr::null_mut();
    };
    let Some(callback) = functions.logger else {
        return std::ptr::null_mut();
    };
    let environment = functions.componentEnvironment;
    let result = catch_unwind(|| {
        // SAFETY: as above.
        let name = unsafe { c_str(instance_name) }.unwrap_or("");
        let logger = Logger::new(
            callback,
            environment,
            CString::new(if name.is_empty() { "?" } else { name }).expect("no NUL in a C string"),
            logging_on != 0,
        );
        let fail = |message: String| {
            logger.log(
                ERROR,
                crate::logging::ERROR,
                &format!("fmi2Instantiate: {message}"),
            );
            None
        };
        if name.is_empty() {
            return fail("the instance name is NULL or empty".into());
        }
        if fmu_type != fmi2::fmi2Type_fmi2CoSimulation {
            return fail(format!(
                "fmuType {fmu_type} is not fmi2CoSimulation: this FMU is Co-Simulation only"
            ));
        }
        let description = M::description();
        let own_guid = description.guid();
        // SAFETY: as above.
        match unsafe { c_str(guid) } {
            Some(g) if g == own_guid => {}
            Some(g) => return fail(format!("wrong GUID {g}: this FMU is {own_guid}")),
            None => return fail("the GUID is NULL".into()),
        }
        let instance: Instance<M> = Instance::new(description, own_guid, logger);
        instance.log_call(|| "fmi2Instantiate".into());
        Some(Box::new(instance))
    });
    match result {
        Ok(Some(instance)) => Box::into_raw(instance) as fmi2Component,
        _ => std::ptr::null_mut(),
    }
}

/// fmi2FreeInstance.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    // SAFETY: an instance from `instantiate`, freed once.
    let instance = unsafe { Box::from_raw(c as *mut Instance<M>) };
    instance.log_call(|| "fmi2FreeInstance".into());
    drop(instance);
}

/// fmi2SetDebugLogging: with no categories, all of them; otherwise each must be
/// declared in the model description.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2::fmi2String,
) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::SetDebugLogging, |inst| {
            let mut names = Vec::with_capacity(n);
            for i in 0..n {
                if categories.is_null() {
                    return refuse("categories is NULL");
                }
                match c_str(*categories.add(i)) {
                    Some(s) => names.push(s),
                    None => return refuse(format!("category {i} is NULL or not UTF-8")),
                }
            }
            match inst.logger.set(logging_on != 0, &names) {
                Ok(()) => Ok(OK),
                Err(unknown) => refuse(format!(
                    "unknown log category `{}` (declared: {})",
                    unknown.0,
                    crate::LOG_CATEGORIES.map(|c| c.name).join(", ")
                )),
            }
        })
    }
}

/// fmi2SetupExperiment: records the start time (the instance's t_0, where its
/// clock starts: [`crate::time`]) and, if defined, the stop time no step may go
/// past.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::SetupExperiment, |inst| {
            if !start_time.is_finite() {
                return refuse(format!("startTime {start_time} is not finite"));
            }
            if stop_time_defined != 0 && (stop_time.is_nan() || stop_time < start_time) {
                return refuse(format!("stopTime {stop_time} is before startTime {start_time}"));
            }
            inst.set_start_time(start_time);
            inst.stop_time = (stop_time_defined != 0).then_some(stop_time);
            Ok(OK)
        })
    }
}

/// fmi2EnterInitializationMode.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn enter_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::EnterInitializationMode, |inst| {
            inst.state = FmuState::InitializationMode;
            Ok(OK)
        })
    }
}

/// fmi2ExitInitializationMode: the model is built from the parameters now; an
/// invalid value is fmi2Error naming the variable.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn exit_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::ExitInitializationMode, |inst| {
            inst.built = false;
            inst.ensure_built()?;
            inst.state = FmuState::StepComplete;
            Ok(OK)
        })
    }
}

/// fmi2Terminate.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn terminate<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::Terminate, |inst| {
            inst.state = FmuState::Terminated;
            Ok(OK)
        })
    }
}

/// fmi2Reset: back to the start values, in state Instantiated.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn reset<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::Reset, |inst| {
            inst.reset();
            Ok(OK)
        })
    }
}

/// The arrays of a get/set call, or an error when one is NULL.
unsafe fn arrays<'a, T>(
    vr: *const fmi2ValueReference,
    value: *const T,
    n: usize,
) -> Result<(&'a [fmi2ValueReference], *const T), ModelError> {
    if n == 0 {
        return Ok((&[], value));
    }
    if vr.is_null() || value.is_null() {
        return Err(ModelError("vr or value is NULL".into()));
    }
    // SAFETY: `vr` points to `n` value references (module docs).
    Ok((unsafe { std::slice::from_raw_parts(vr, n) }, value))
}

macro_rules! getter {
    ($fn_name:ident, $func:ident, $ty:ident, $c_ty:ty, $field:ident, $to_c:expr) => {
        /// The fmi2Get function of this type: outputs are computed first if an
        /// input or the state changed.
        ///
        /// # Safety
        /// As the module documentation says.
        pub unsafe fn $fn_name<M: Model>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *mut $c_ty,
        ) -> fmi2Status {
            unsafe {
                guarded::<M>(c, Function::$func, |inst| {
                    let (vrs, _) = arrays(vr, value as *const $c_ty, n)?;
                    for (i, r) in vrs.iter().enumerate() {
                        let Some(access) = inst.access.get(VarType::$ty, *r) else {
                            return refuse(format!(
                                "unknown {} value reference {r}",
                                VarType::$ty.element()
                            ));
                        };
                        if access.is_computed() {
                            let real = (VarType::$ty == VarType::Real).then_some(*r);
                            inst.ensure_outputs(real)?;
                        }
                        *value.add(i) = $to_c(inst.values.$field[*r as usize]);
                    }
                    Ok(OK)
                })
            }
        }
    };
}

macro_rules! setter {
    ($fn_name:ident, $func:ident, $ty:ident, $c_ty:ty, $field:ident, $from_c:expr) => {
        /// The fmi2Set function of this type: checked against the table (inputs
        /// any time; parameters before fmi2ExitInitializationMode; outputs
        /// never). Values are checked by the model when it uses them.
        ///
        /// # Safety
        /// As the module documentation says.
        pub unsafe fn $fn_name<M: Model>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *const $c_ty,
        ) -> fmi2Status {
            unsafe {
                guarded::<M>(c, Function::$func, |inst| {
                    let (vrs, value) = arrays(vr, value, n)?;
                    // The lockstep call: inputs only, which may be set in any
                    // state. The same outcome as the general rule below, in one
                    // pass over the table.
                    let is_input = |r: &fmi2ValueReference| {
                        inst.access
                            .get(VarType::$ty, *r)
                            .is_some_and(|a| a.causality == modeldesc::Causality::Input)
                    };
                    if vrs.iter().all(is_input) {
                        for (i, r) in vrs.iter().enumerate() {
                            inst.values.$field[*r as usize] = $from_c(*value.add(i));
                        }
                        inst.outputs_stale = true;
                        return Ok(OK);
                    }
                    for r in vrs {
                        let Some(access) = inst.access.get(VarType::$ty, *r) else {
                            return refuse(format!(
                                "unknown {} value reference {r}",
                                VarType::$ty.element()
                            ));
                        };
                        if let Some(why) = access.refuse_set(inst.state) {
                            return refuse(format!("`{}` {why}", inst.name_of(VarType::$ty, *r)));
                        }
                    }
                    for (i, r) in vrs.iter().enumerate() {
                        let access = inst.access.get(VarType::$ty, *r).expect("checked above");
                        if access.causality == modeldesc::Causality::Parameter {
                            inst.built = inst.built && inst.state == FmuState::StepComplete;
                        }
                        inst.values.$field[*r as usize] = $from_c(*value.add(i));
                    }
                    inst.outputs_stale = true;
                    Ok(OK)
                })
            }
        }
    };
}

getter!(get_real, GetReal, Real, fmi2Real, real, |v: f64| v);
getter!(
    get_integer,
    GetInteger,
    Integer,
    fmi2::fmi2Integer,
    integer,
    |v: i32| v
);
getter!(
    get_boolean,
    GetBoolean,
    Boolean,
    fmi2Boolean,
    boolean,
    |v: bool| v as fmi2Boolean
);
setter!(set_real, SetReal, Real, fmi2Real, real, |v: f64| v);
setter!(
    set_integer,
    SetInteger,
    Integer,
    fmi2::fmi2Integer,
    integer,
    |v: i32| v
);
setter!(
    set_boolean,
    SetBoolean,
    Boolean,
    fmi2Boolean,
    boolean,
    |v: fmi2Boolean| v != 0
);

/// fmi2GetString: the FMUs have no String variables.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn get_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    _value: *mut fmi2::fmi2String,
) -> fmi2Status {
    unsafe { guarded::<M>(c, Function::GetString, |_| no_strings(vr, n)) }
}

/// fmi2SetString: the FMUs have no String variables.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn set_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    _value: *const fmi2::fmi2String,
) -> fmi2Status {
    unsafe { guarded::<M>(c, Function::SetString, |_| no_strings(vr, n)) }
}

unsafe fn no_strings(vr: *const fmi2ValueReference, n: usize) -> Outcome {
    if n == 0 {
        return Ok(OK);
    }
    let first = if vr.is_null() { None } else { Some(unsafe { *vr }) };
    refuse(format!(
        "unknown String value reference {}: this FMU has no String variables",
        first.map_or("(NULL)".into(), |v| v.to_string())
    ))
}

/// fmi2DoStep from `t` over `h`. The plumbing owns time ([`crate::time`]): `t`
/// must be the instance's time, `h` a positive integer multiple n of the
/// model's sample period (at most [`crate::MAX_SAMPLES_PER_STEP`] of them), or
/// positive and finite for a variable-step model, and the step may not end past
/// the stopTime of fmi2SetupExperiment (when defined), as FMI 2.0 requires — all
/// within [`crate::TIME_TOLERANCE`]. Otherwise fmi2Error with the reason logged
/// and nothing changed. A step of n periods runs n samples with the inputs held;
/// if one fails, the step is undone.
///
/// # Safety
/// As the module documentation says.
#[inline]
pub unsafe fn do_step<M: Model>(
    c: fmi2Component,
    t: fmi2Real,
    h: fmi2Real,
    _no_set_fmu_state_prior: fmi2Boolean,
) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::DoStep, |inst| {
            inst.step(t, h)?;
            Ok(OK)
        })
    }
}

/// fmi2CancelStep: only legal while a step is in progress, which never happens
/// (fmi2DoStep is synchronous), so always an illegal call sequence.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn cancel_step<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe { guarded::<M>(c, Function::CancelStep, |_| refuse("no step is in progress")) }
}

/// fmi2GetFMUstate: saves everything into a new or the given FMU state.
///
/// # Safety
/// As the module documentation says; `state` points to NULL or to a state of
/// this FMU.
pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2::fmi2FMUstate) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::GetFMUstate, |inst| {
            if state.is_null() {
                return refuse("FMUstate is NULL");
            }
            let snapshot = inst.snapshot();
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(snapshot)) as fmi2::fmi2FMUstate;
            } else {
                *(*state as *mut Snapshot<M::State>) = snapshot;
            }
            Ok(OK)
        })
    }
}

/// fmi2SetFMUstate: restores a state from fmi2GetFMUstate or
/// fmi2DeSerializeFMUstate; on error nothing changes.
///
/// # Safety
/// As the module documentation says; `state` is a state of this FMU.
pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2::fmi2FMUstate) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::SetFMUstate, |inst| {
            if state.is_null() {
                return refuse("FMUstate is NULL");
            }
            let snapshot = &*(state as *const Snapshot<M::State>);
            inst.restore(snapshot)?;
            Ok(OK)
        })
    }
}

/// fmi2FreeFMUstate.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2::fmi2FMUstate) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::FreeFMUstate, |_| {
            if !state.is_null() && !(*state).is_null() {
                drop(Box::from_raw(*state as *mut Snapshot<M::State>));
                *state = std::ptr::null_mut();
            }
            Ok(OK)
        })
    }
}

unsafe fn encoded<M: Model>(inst: &Instance<M>, state: fmi2::fmi2FMUstate) -> Result<Vec<u8>, ModelError> {
    if state.is_null() {
        return Err(ModelError("FMUstate is NULL".into()));
    }
    let snapshot = unsafe { &*(state as *const Snapshot<M::State>) };
    Ok(snapshot::encode(snapshot, &inst.guid, M::STATE_VERSION))
}

/// fmi2SerializedFMUstateSize.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi2Component,
    state: fmi2::fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::SerializedFMUstateSize, |inst| {
            if size.is_null() {
                return refuse("size is NULL");
            }
            *size = encoded(inst, state)?.len();
            Ok(OK)
        })
    }
}

/// fmi2SerializeFMUstate: the versioned, checked layout of [`crate::snapshot`].
///
/// # Safety
/// As the module documentation says.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi2Component,
    state: fmi2::fmi2FMUstate,
    bytes: *mut fmi2::fmi2Byte,
    size: usize,
) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::SerializeFMUstate, |inst| {
            let blob = encoded(inst, state)?;
            if bytes.is_null() || size < blob.len() {
                return refuse(format!(
                    "the buffer of {size} bytes is too small for the {} bytes of the state",
                    blob.len()
                ));
            }
            std::ptr::copy_nonoverlapping(blob.as_ptr(), bytes as *mut u8, blob.len());
            Ok(OK)
        })
    }
}

/// fmi2DeSerializeFMUstate into a new state, or into the one `*state` points to
/// if it is not NULL: a blob that is foreign, truncated or corrupt is fmi2Error.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    bytes: *const fmi2::fmi2Byte,
    size: usize,
    state: *mut fmi2::fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::DeSerializeFMUstate, |inst| {
            if bytes.is_null() || state.is_null() {
                return refuse("bytes or FMUstate is NULL");
            }
            let blob = std::slice::from_raw_parts(bytes as *const u8, size);
            let snapshot: Snapshot<M::State> = snapshot::decode(blob, &inst.guid, M::STATE_VERSION)?;
            if !snapshot.values.fits(&inst.description) {
                return refuse("the serialized FMU state does not fit this FMU's variables");
            }
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(snapshot)) as fmi2::fmi2FMUstate;
            } else {
                // A state given for re-use (FMI 2.0 allows it): overwritten in place.
                *(*state as *mut Snapshot<M::State>) = snapshot;
            }
            Ok(OK)
        })
    }
}

/// A function the FMU does not provide (its capability flag is false): logged,
/// fmi2Error, in the state machine like the others.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn unsupported<M: Model>(c: fmi2Component, function: Function, why: &str) -> fmi2Status {
    unsafe { guarded::<M>(c, function, |_| refuse(format!("not supported: {why}"))) }
}

/// fmi2GetStatus: fmi2DoStep never returns fmi2Pending, so there is no status to
/// ask for.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn get_status<M: Model>(c: fmi2Component, kind: fmi2::fmi2StatusKind) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::GetStatus, |_| {
            refuse(format!(
                "not supported for status kind {kind}: fmi2DoStep is synchronous and never pending"
            ))
        })
    }
}

/// fmi2GetRealStatus: fmi2LastSuccessfulTime is the instance's time (its clock,
/// [`crate::time`]).
///
/// # Safety
/// As the module documentation says.
pub unsafe fn get_real_status<M: Model>(
    c: fmi2Component,
    kind: fmi2::fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::GetRealStatus, |inst| {
            if kind != fmi2::fmi2StatusKind_fmi2LastSuccessfulTime || value.is_null() {
                return refuse(format!(
                    "not supported for status kind {kind} (only fmi2LastSuccessfulTime)"
                ));
            }
            *value = inst.time();
            Ok(OK)
        })
    }
}

/// fmi2GetIntegerStatus: no Integer status kind exists.
///
/// # Safety
/// As the module documentation says.
pub unsafe fn get_integer_status<M: Model>(
    c: fmi2Component,
    kind: fmi2::fmi2StatusKind,
    _value: *mut fmi2::fmi2Integer,
) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::GetIntegerStatus, |_| {
            refuse(format!("not supported for status kind {kind}"))
        })
    }
}

/// fmi2GetBooleanStatus: fmi2Terminated is false (the FMU never asks to stop).
///
/// # Safety
/// As the module documentation says.
pub unsafe fn get_boolean_status<M: Model>(
    c: fmi2Component,
    kind: fmi2::fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::GetBooleanStatus, |_| {
            if kind != fmi2::fmi2StatusKind_fmi2Terminated || value.is_null() {
                return refuse(format!(
                    "not supported for status kind {kind} (only fmi2Terminated)"
                ));
            }
            *value = fmi2::fmi2False as fmi2Boolean;
            Ok(OK)
        })
    }
}

/// fmi2GetStringStatus: fmi2PendingStatus does not exist here (no step is ever
/// pending).
///
/// # Safety
/// As the module documentation says.
pub unsafe fn get_string_status<M: Model>(
    c: fmi2Component,
    kind: fmi2::fmi2StatusKind,
    _value: *mut fmi2::fmi2String,
) -> fmi2Status {
    unsafe {
        guarded::<M>(c, Function::GetStringStatus, |_| {
            refuse(format!(
                "not supported for status kind {kind}: no step is ever pending"
            ))
        })
    }
}
