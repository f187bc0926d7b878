//! The model-independent conformance suite (feature `conformance`): the FMI 2.0
//! state machine, argument checking, FMU states and time, checked through the C
//! ABI of a built FMU with the importer `fmu-import` — the same checks for every
//! FMU of the project, whatever its model, since they test this crate.
//!
//! An FMU's tests run the whole suite, one `#[test]` per check, with
//! [`conformance_tests!`](crate::conformance_tests):
//!
//! ```ignore
//! fn subject() -> fmu_export::conformance::Subject {
//!     fmu_export::conformance::Subject::new(common::fmu())
//! }
//! fmu_export::conformance_tests!(subject());
//! ```
//!
//! Each check is also a function of this module, taking the [`Subject`]. The
//! checks only use what every FMU has: its modelDescription.xml (its default
//! experiment's step size, which the FMU must accept from every communication
//! point it reaches, its first Real input and output, a fixed parameter) and the
//! messages the plumbing logs.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use fmu_import::fmi2::{self, fmi2Status_fmi2Error as ERROR, fmi2Status_fmi2OK as OK};
use fmu_import::{CallError, Fmu, Instance, Status};

/// The FMU under test, and what the suite needs to know of it.
#[derive(Debug, Clone)]
pub struct Subject {
    fmu: Arc<Fmu>,
    step: f64,
    refused_steps: Vec<f64>,
}

impl Subject {
    /// The loaded FMU; steps of its default experiment's step size.
    ///
    /// # Panics
    /// If its modelDescription.xml has no DefaultExperiment step size.
    pub fn new(fmu: Arc<Fmu>) -> Self {
        let step = fmu
            .description()
            .default_experiment
            .map(|(_, _, step)| step)
            .filter(|h| h.is_finite() && *h > 0.0)
            .expect("the FMU's DefaultExperiment has a positive stepSize");
        Self {
            fmu,
            step,
            refused_steps: Vec::new(),
        }
    }

    /// Step sizes the FMU refuses from startTime besides those every FMU refuses
    /// (zero, negative, not finite), e.g. half the period of a sampled model.
    pub fn refusing_steps(mut self, steps: &[f64]) -> Self {
        self.refused_steps.extend_from_slice(steps);
        self
    }

    /// The FMU.
    pub fn fmu(&self) -> &Arc<Fmu> {
        &self.fmu
    }

    /// The step size the suite uses.
    pub fn step(&self) -> f64 {
        self.step
    }

    fn fresh(&self, name: &str) -> Instance {
        self.fmu.instantiate(name, false).unwrap()
    }

    fn initialised(&self, name: &str) -> Instance {
        let mut c = self.fresh(name);
        c.setup_experiment(0.0, None).unwrap();
        c.enter_initialization_mode().unwrap();
        c.exit_initialization_mode().unwrap();
        c
    }

    /// The first variable of type Real with `causality`.
    fn first_real(&self, causality: &str) -> (String, u32) {
        self.fmu
            .description()
            .variables
            .iter()
            .find(|v| v.var_type == "Real" && v.causality == causality)
            .map(|v| (v.name.clone(), v.value_reference))
            .unwrap_or_else(|| panic!("the FMU has a Real {causality}"))
    }

    /// Every step size the FMU refuses from startTime.
    fn refused_steps(&self) -> Vec<f64> {
        let h = self.step;
        [0.0, -h, f64::NAN, f64::INFINITY, -f64::INFINITY]
            .into_iter()
            .chain(self.refused_steps.iter().copied())
            .collect()
    }
}

/// The cdylib `lib<name>.so` (`<name>.dll` on Windows) that cargo built for the running test binary (in
/// its directory or the one above).
///
/// # Panics
/// If there is none.
pub fn built_library(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let deps = exe.parent().unwrap();
    let file = format!(
        "{}{name}{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    [deps.join(&file), deps.join("..").join(&file)]
        .into_iter()
        .find(|p| p.exists())
        .unwrap_or_else(|| panic!("{file} next to the test binary"))
}

/// The variable that names a directory of packaged FMUs, unpacked one per folder
/// named by model identifier: where it is set, [`unpacked_fmu`] tests those instead
/// of the cdylib cargo built (scripts/test.sh runs the FMUs' tests so on the win64
/// DLLs of the .fmu files, under Wine).
pub const UNPACKED_FMUS_VAR: &str = "PENDUBOT_UNPACKED_FMUS";

/// The unpacked FMU of `md` under test: `$PENDUBOT_UNPACKED_FMUS/<model identifier>`
/// where that is set, else the [`built_library`] laid out with the generated
/// modelDescription.xml in `tmp_dir/unpacked-<test binary>` (afresh at each run, so
/// nothing piles up). Pass the test crate's `env!("CARGO_TARGET_TMPDIR")`.
///
/// # Panics
/// If the library is missing or the directory cannot be written.
pub fn unpacked_fmu(md: &modeldesc::ModelDescription, tmp_dir: &Path) -> PathBuf {
    if let Some(unpacked) = std::env::var_os(UNPACKED_FMUS_VAR) {
        return PathBuf::from(unpacked).join(md.model_identifier);
    }
    let library = built_library(md.model_identifier);
    let binary = std::env::current_exe().unwrap();
    let name = binary.file_stem().unwrap().to_string_lossy().into_owned();
    let dir = tmp_dir.join(format!("unpacked-{name}"));
    fmu_import::write_unpacked(&dir, &modeldesc::xml::write(md), md.model_identifier, &library).unwrap();
    dir
}

/// The last message the instance logged.
pub fn last_message(c: &Instance) -> String {
    c.messages().last().map(|m| m.message.clone()).unwrap_or_default()
}

/// `result` is fmi2Error and the last message says "illegal call sequence" and
/// names `function`.
pub fn assert_illegal(c: &Instance, result: Result<(), CallError>, function: &str) {
    let err = result.expect_err("must be refused");
    assert_eq!(err.status, Status::Error);
    let msg = last_message(c);
    assert!(
        msg.contains("illegal call sequence") && msg.contains(function),
        "{msg}"
    );
}

/// `result` is fmi2Error and the last message contains each of `words`.
pub fn assert_refused(c: &Instance, result: Result<(), CallError>, words: &[&str]) {
    let err = result.expect_err("must be refused");
    assert_eq!(err.status, Status::Error);
    let msg = last_message(c);
    for w in words {
        assert!(msg.contains(w), "`{w}` not in: {msg}");
    }
}

/// fmi2GetRealStatus(fmi2LastSuccessfulTime).
pub fn last_successful_time(c: &Instance) -> Result<f64, CallError> {
    let mut t = f64::NAN;
    // SAFETY: a live instance and a pointer to one Real.
    let s = unsafe {
        c.fmu().binding().fmi2GetRealStatus(
            c.component(),
            fmi2::fmi2StatusKind_fmi2LastSuccessfulTime,
            &mut t,
        )
    };
    c.check("fmi2GetRealStatus", s).map(|_| t)
}

/// fmi2DoStep before initialisation is an illegal call sequence, after which only
/// get, reset, free and FMU states work.
pub fn do_step_before_initialisation_is_an_illegal_call_sequence(s: &Subject) {
    let mut c = s.fresh("early");
    let r = c.do_step(0.0, s.step);
    assert_illegal(&c, r, "fmi2DoStep");
    // The instance is now in state Error: only Get, Reset and Free work.
    let r = c.setup_experiment(0.0, None);
    assert_illegal(&c, r, "fmi2SetupExperiment");
    c.reset().unwrap();
    c.setup_experiment(0.0, None).unwrap();
}

/// fmi2SetupExperiment in initialisation mode or after it is an illegal call
/// sequence.
pub fn setup_experiment_after_initialisation_is_an_illegal_call_sequence(s: &Subject) {
    let mut c = s.initialised("late");
    let r = c.setup_experiment(0.0, None);
    assert_illegal(&c, r, "fmi2SetupExperiment");
    let mut c = s.fresh("init");
    c.enter_initialization_mode().unwrap();
    let r = c.setup_experiment(0.0, None);
    assert_illegal(&c, r, "fmi2SetupExperiment");
}

/// After a refused step (each of the refused step sizes) only get, reset, free
/// and FMU states work; a state taken before the error brings the instance back.
pub fn after_an_error_only_get_reset_free_and_fmu_states_work(s: &Subject) {
    let (_, output) = s.first_real("output");
    let (_, input) = s.first_real("input");
    for bad in s.refused_steps() {
        let mut c = s.initialised("after");
        let saved = c.get_state().unwrap();
        assert!(c.do_step(0.0, bad).is_err(), "{bad}");
        let mut y = [0.0];
        c.get_real(&[output], &mut y).unwrap();
        let r = c.set_real(&[input], &[1.0]);
        assert_illegal(&c, r, "fmi2SetReal");
        let r = c.do_step(0.0, s.step);
        assert_illegal(&c, r, "fmi2DoStep");
        let r = c.terminate();
        assert_illegal(&c, r, "fmi2Terminate");
        let r = c.exit_initialization_mode();
        assert_illegal(&c, r, "fmi2ExitInitializationMode");
        // A state taken before the error brings the instance back.
        c.set_state(&saved).unwrap();
        c.do_step(0.0, s.step).unwrap();
        c.free_state(saved).unwrap();
        c.reset().unwrap();
        c.setup_experiment(0.0, None).unwrap();
    }
}

/// fmi2Instantiate gives NULL, with a logged reason where there is a logger, for a
/// wrong GUID, a NULL or empty name, no logger or no callbacks, and Model
/// Exchange; any resource location is fine.
pub fn a_wrong_guid_a_bad_name_or_a_missing_logger_give_null(s: &Subject) {
    use std::ffi::CString;
    let fmu = s.fmu();
    let guid = fmu.description().guid.clone();
    let err = Instance::new(fmu.clone(), Some("x"), Some("{not-the-guid}"), None, false, false).unwrap_err();
    assert!(err.message.contains("wrong GUID"), "{}", err.message);
    let err = Instance::new(fmu.clone(), None, Some(&guid), None, false, false).unwrap_err();
    assert!(err.message.contains("instance name"), "{}", err.message);
    let err = Instance::new(fmu.clone(), Some(""), Some(&guid), None, false, false).unwrap_err();
    assert!(err.message.contains("instance name"), "{}", err.message);
    assert!(Instance::new(fmu.clone(), Some("x"), None, None, false, false).is_err());
    // No logger, or no callbacks at all: NULL.
    let name = CString::new("x").unwrap();
    let guid_c = CString::new(guid.clone()).unwrap();
    let callbacks = fmi2::fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    let b = fmu.binding();
    // SAFETY: NUL-terminated strings, and callbacks that are valid or NULL.
    unsafe {
        let c = b.fmi2Instantiate(
            name.as_ptr(),
            fmi2::fmi2Type_fmi2CoSimulation,
            guid_c.as_ptr(),
            std::ptr::null(),
            &callbacks,
            0,
            0,
        );
        assert!(c.is_null());
        let c = b.fmi2Instantiate(
            name.as_ptr(),
            fmi2::fmi2Type_fmi2CoSimulation,
            guid_c.as_ptr(),
            std::ptr::null(),
            std::ptr::null(),
            0,
            0,
        );
        assert!(c.is_null());
    }
    // Model Exchange is refused: the FMU is Co-Simulation only.
    let err = Instance::new_of_type(
        fmu.clone(),
        fmi2::fmi2Type_fmi2ModelExchange,
        Some("x"),
        Some(&guid),
        None,
        false,
        false,
    )
    .unwrap_err();
    assert!(err.message.contains("Co-Simulation only"), "{}", err.message);
    // Resource locations: NULL, empty, file:/ and file:/// are all fine.
    for location in [
        None,
        Some(""),
        Some("file:/"),
        Some("file:///"),
        Some("file:///tmp/x/resources"),
    ] {
        let mut c = Instance::new(fmu.clone(), Some("r"), Some(&guid), location, false, false).unwrap();
        c.setup_experiment(0.0, None).unwrap();
    }
}

/// A step size that is zero, negative or not finite — or one the subject refuses
/// — is fmi2Error naming communicationStepSize, and nothing moves.
pub fn a_step_that_is_not_positive_and_finite_is_refused(s: &Subject) {
    for h in s.refused_steps() {
        let mut c = s.initialised("step");
        let saved = c.get_state().unwrap();
        let r = c.do_step(0.0, h);
        assert_refused(&c, r, &["fmi2DoStep", "communicationStepSize"]);
        c.set_state(&saved).unwrap();
        c.free_state(saved).unwrap();
        assert_eq!(last_successful_time(&c).unwrap(), 0.0, "{h}");
        c.do_step(0.0, s.step).unwrap();
    }
}

/// A step that would end past the stopTime of fmi2SetupExperiment is fmi2Error;
/// ending on it up to rounding is fine; fmi2Reset forgets it.
pub fn a_step_past_the_stop_time_is_refused(s: &Subject) {
    let h = s.step;
    let stop = 3.0 * h;
    let mut c = s.fresh("stop");
    c.setup_experiment(0.0, Some(stop)).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    c.do_step(0.0, 2.0 * h).unwrap();
    // Ending at the stop time, up to rounding, is fine.
    c.do_step(2.0 * h, h * (1.0 + 1e-12)).unwrap();
    let err = c.do_step(stop, h).unwrap_err();
    assert_eq!(err.status, Status::Error);
    assert!(
        last_message(&c).contains(&format!("past the stopTime {stop}")),
        "{}",
        last_message(&c)
    );
    // fmi2Reset forgets it; without a stop time any step is fine.
    c.reset().unwrap();
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    c.do_step(0.0, 10.0).unwrap();
}

/// currentCommunicationPoint must be the FMU's time: a rounded one is accepted,
/// another (or the same point twice) is fmi2Error naming it.
pub fn a_wrong_communication_point_is_refused_and_a_rounded_one_accepted(s: &Subject) {
    let h = s.step;
    let mut c = s.initialised("time");
    c.do_step(0.0, h).unwrap();
    c.do_step(h + 1e-16, h).unwrap();
    let err = c.do_step(5.0 * h, h).unwrap_err();
    assert_eq!(err.status, Status::Error);
    assert!(
        last_message(&c).contains("currentCommunicationPoint"),
        "{}",
        last_message(&c)
    );
    let mut c = s.initialised("time2");
    assert!(c.do_step(0.0, h).is_ok());
    assert!(c.do_step(0.0, h).is_err(), "the same point twice");
    for t in [f64::NAN, f64::INFINITY, -h] {
        let mut c = s.initialised("time3");
        let r = c.do_step(t, h);
        assert_refused(&c, r, &["currentCommunicationPoint"]);
    }
}

/// The time starts at fmi2SetupExperiment's startTime and follows the steps
/// (fmi2LastSuccessfulTime); fmi2Reset and a new startTime start it again.
pub fn the_time_starts_at_the_start_time_and_follows_the_steps(s: &Subject) {
    let h = s.step;
    let mut c = s.fresh("clock");
    c.setup_experiment(2.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    assert_eq!(last_successful_time(&c).unwrap(), 2.0);
    let r = c.do_step(0.0, h);
    assert_refused(&c, r, &["currentCommunicationPoint"]);
    c.reset().unwrap();
    c.setup_experiment(2.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    for k in 0..100u64 {
        c.do_step(2.0 + k as f64 * h, h).unwrap();
    }
    let t = last_successful_time(&c).unwrap();
    assert!((t - (2.0 + 100.0 * h)).abs() < 1e-12, "{t}");
    c.reset().unwrap();
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    assert_eq!(last_successful_time(&c).unwrap(), 0.0);
    c.do_step(0.0, h).unwrap();
}

/// An FMU state carries the time: set back, the FMU is at the time it was saved
/// (in this instance, and deserialized in a fresh one).
pub fn fmu_states_carry_the_time(s: &Subject) {
    let h = s.step;
    let mut c = s.initialised("states");
    for k in 0..10u64 {
        c.do_step(k as f64 * h, h).unwrap();
    }
    let at_save = last_successful_time(&c).unwrap();
    let saved = c.get_state().unwrap();
    let blob = c.serialize_state(&saved).unwrap();
    for k in 10..20u64 {
        c.do_step(k as f64 * h, h).unwrap();
    }
    c.set_state(&saved).unwrap();
    assert_eq!(last_successful_time(&c).unwrap(), at_save);
    let r = c.do_step(at_save + 10.0 * h, h);
    assert_refused(&c, r, &["currentCommunicationPoint"]);
    c.set_state(&saved).unwrap();
    c.do_step(at_save, h).unwrap();
    c.free_state(saved).unwrap();
    // In a fresh instance, at another start time: the saved time.
    let mut other = s.fresh("other");
    other.setup_experiment(7.0, None).unwrap();
    let st = other.deserialize_state(&blob).unwrap();
    other.set_state(&st).unwrap();
    other.free_state(st).unwrap();
    assert_eq!(last_successful_time(&other).unwrap(), at_save);
    other.do_step(at_save, h).unwrap();
}

/// fmi2DoStep(0, 1e9) returns at once (refused, or one step of a variable-step
/// model), whatever the model.
pub fn a_huge_step_returns_at_once(s: &Subject) {
    let mut c = s.initialised("huge");
    let started = Instant::now();
    let _ = c.do_step(0.0, 1e9);
    let took = started.elapsed();
    assert!(took < Duration::from_secs(2), "fmi2DoStep(0, 1e9) took {took:?}");
}

/// Garbage, truncated, corrupt and empty blobs are refused by
/// fmi2DeSerializeFMUstate with a message.
pub fn garbage_foreign_and_truncated_state_blobs_are_refused(s: &Subject) {
    let mut c = s.initialised("blob");
    let st = c.get_state().unwrap();
    let blob = c.serialize_state(&st).unwrap();
    for bad in [
        b"garbage, not a state".to_vec(),
        blob[..blob.len() - 1].to_vec(),
        blob[..20].to_vec(),
        Vec::new(),
        {
            let mut b = blob.clone();
            let i = b.len() / 2;
            b[i] ^= 1;
            b
        },
    ] {
        let mut c = s.initialised("blob2");
        let err = c.deserialize_state(&bad).unwrap_err();
        assert_eq!(err.status, Status::Error);
        assert!(
            last_message(&c).contains("serialized FMU state"),
            "{}",
            last_message(&c)
        );
    }
}

/// fmi2SetDebugLogging honours the declared categories; an error is not reported
/// with an older message.
pub fn debug_logging_honours_the_declared_categories(s: &Subject) {
    let mut c = s.fresh("log");
    c.set_debug_logging(true, &["logCalls"]).unwrap();
    c.setup_experiment(0.0, None).unwrap();
    assert!(c
        .messages()
        .iter()
        .any(|m| m.category == "logCalls" && m.message == "fmi2SetupExperiment"));
    c.set_debug_logging(false, &[]).unwrap();
    c.clear_messages();
    c.enter_initialization_mode().unwrap();
    assert!(c.messages().is_empty());
    let err = c.set_debug_logging(true, &["logNoSuchThing"]).unwrap_err();
    assert_eq!(err.status, Status::Error);
    // The importer does not pass off an older message as this error's.
    assert_eq!(err.message, "(the FMU logged no message for this call)");
    let m = c.messages();
    assert!(
        m.is_empty(),
        "errors are off too after set_debug_logging(false, all): {m:?}"
    );
    // An error the FMU does not log (all categories off) is not reported with the
    // message of an earlier one.
    let mut c = s.fresh("stale");
    assert!(c.do_step(0.0, s.step).is_err());
    assert!(last_message(&c).contains("fmi2DoStep"));
    c.set_debug_logging(false, &[]).unwrap();
    let err = c.setup_experiment(0.0, None).unwrap_err();
    assert!(!err.message.contains("fmi2DoStep"), "{}", err.message);
    let mut c = s.fresh("log2");
    assert!(c.set_debug_logging(true, &["logNoSuchThing"]).is_err());
    assert!(last_message(&c).contains("unknown log category `logNoSuchThing`"));
}

/// A fixed parameter after fmi2ExitInitializationMode, an output, or an unknown
/// value reference cannot be set.
pub fn fixed_parameters_outputs_and_unknown_references_cannot_be_set(s: &Subject) {
    let fixed = s
        .fmu
        .description()
        .variables
        .iter()
        .find(|v| v.var_type == "Real" && v.causality == "parameter" && v.variability == "fixed")
        .map(|v| (v.name.clone(), v.value_reference));
    if let Some((name, vr)) = fixed {
        let mut c = s.initialised("fixed");
        let err = c.set_real(&[vr], &[2.0]).unwrap_err();
        assert_eq!(err.status, Status::Error);
        assert!(
            last_message(&c).contains(&format!("`{name}` is a fixed parameter")),
            "{}",
            last_message(&c)
        );
    }
    let (name, output) = s.first_real("output");
    let mut c = s.initialised("output");
    let r = c.set_real(&[output], &[2.0]);
    assert_refused(&c, r, &[&format!("`{name}` is computed by the FMU")]);
    assert!(c.set_real(&[999], &[2.0]).is_err());
    assert!(last_message(&c).contains("illegal call sequence"));
    let mut c = s.initialised("unknown");
    let r = c.set_real(&[999], &[2.0]);
    assert_refused(&c, r, &["unknown Real value reference 999"]);
}

/// Functions the FMU does not provide log "not supported" and return fmi2Error;
/// fmi2CancelStep is an illegal call sequence; fmi2Terminated is false.
pub fn unsupported_functions_log_and_return_error(s: &Subject) {
    let c = s.initialised("unsupported");
    let b = s.fmu.binding();
    let mut x = [0.0];
    let vr_ = [0u32];
    let order = [1i32];
    // SAFETY: a live instance; arrays of one element.
    unsafe {
        let st = b.fmi2GetDirectionalDerivative(
            c.component(),
            vr_.as_ptr(),
            1,
            vr_.as_ptr(),
            1,
            x.as_ptr(),
            x.as_mut_ptr(),
        );
        assert_eq!(st, ERROR);
        assert!(last_message(&c).contains("not supported"));
    }
    let c = s.initialised("unsupported2");
    // SAFETY: as above.
    unsafe {
        let st = b.fmi2SetRealInputDerivatives(c.component(), vr_.as_ptr(), 1, order.as_ptr(), x.as_ptr());
        assert_eq!(st, ERROR);
    }
    let c = s.initialised("cancel");
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(b.fmi2CancelStep(c.component()), ERROR);
        assert!(last_message(&c).contains("illegal call sequence"));
    }
    let c = s.initialised("status");
    let mut terminated = 1;
    // SAFETY: a live instance and pointers to one value.
    unsafe {
        let st = b.fmi2GetBooleanStatus(
            c.component(),
            fmi2::fmi2StatusKind_fmi2Terminated,
            &mut terminated,
        );
        assert_eq!((st, terminated), (OK, 0));
        let mut status = 0;
        assert_eq!(
            b.fmi2GetStatus(c.component(), fmi2::fmi2StatusKind_fmi2DoStepStatus, &mut status),
            ERROR
        );
    }
}

/// fmi2GetVersion and fmi2GetTypesPlatform are the constants; NULL instances are
/// refused, not dereferenced.
pub fn version_and_platform_are_constants(s: &Subject) {
    let b = s.fmu.binding();
    // SAFETY: the functions return static NUL-terminated strings; NULL instances
    // are part of what is checked.
    unsafe {
        assert_eq!(
            std::ffi::CStr::from_ptr(b.fmi2GetVersion()).to_str().unwrap(),
            "2.0"
        );
        assert_eq!(
            std::ffi::CStr::from_ptr(b.fmi2GetTypesPlatform())
                .to_str()
                .unwrap(),
            "default"
        );
        // NULL instances are refused, not dereferenced.
        assert_eq!(b.fmi2DoStep(std::ptr::null_mut(), 0.0, s.step, 0), ERROR);
        b.fmi2FreeInstance(std::ptr::null_mut());
    }
}

/// FMUComplianceChecker's simulation loop (fmi2_cs_sim.c) over the default
/// experiment: `tnext = tcur + h`, the last step clipped to `tend − tcur`, the
/// inputs set before each step. Every step is accepted and the FMU ends at tend.
pub fn fmu_check_time_arithmetic_runs_to_the_end(s: &Subject) {
    let (tstart, tend, mut h) = s
        .fmu
        .description()
        .default_experiment
        .expect("a DefaultExperiment");
    let (_, input) = s.first_real("input");
    let (_, output) = s.first_real("output");
    let mut c = s.fresh("fmuCheck");
    c.setup_experiment(tstart, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    let (mut tcur, mut steps) = (tstart, 0u64);
    let mut y = [0.0];
    let start_value = c.get_real(&[input], &mut y).map(|_| y[0]).unwrap();
    while tcur < tend {
        let mut tnext = tcur + h;
        if tnext > tend - 1e-3 * h {
            h = tend - tcur;
            tnext = tend;
        }
        c.set_real(&[input], &[start_value]).unwrap();
        c.do_step(tcur, h)
            .unwrap_or_else(|e| panic!("step {steps} from {tcur} over {h}: {e}"));
        c.get_real(&[output], &mut y).unwrap();
        tcur = tnext;
        steps += 1;
    }
    let t = last_successful_time(&c).unwrap();
    assert!((t - tend).abs() <= 1e-9 * tend.abs(), "{t} {tend}");
    c.terminate().unwrap();
}

/// One `#[test]` per check of [`conformance`](crate::conformance), on the
/// [`Subject`](crate::conformance::Subject) that `$subject` evaluates to (once
/// per test).
#[macro_export]
macro_rules! conformance_tests {
    ($subject:expr) => {
        $crate::conformance_tests!(@each $subject;
            do_step_before_initialisation_is_an_illegal_call_sequence,
            setup_experiment_after_initialisation_is_an_illegal_call_sequence,
            after_an_error_only_get_reset_free_and_fmu_states_work,
            a_wrong_guid_a_bad_name_or_a_missing_logger_give_null,
            a_step_that_is_not_positive_and_finite_is_refused,
            a_step_past_the_stop_time_is_refused,
            a_wrong_communication_point_is_refused_and_a_rounded_one_accepted,
            the_time_starts_at_the_start_time_and_follows_the_steps,
            fmu_states_carry_the_time,
            a_huge_step_returns_at_once,
            garbage_foreign_and_truncated_state_blobs_are_refused,
            debug_logging_honours_the_declared_categories,
            fixed_parameters_outputs_and_unknown_references_cannot_be_set,
            unsupported_functions_log_and_return_error,
            version_and_platform_are_constants,
            fmu_check_time_arithmetic_runs_to_the_end,
        );
    };
    (@each $subject:expr; $($check:ident,)*) => {
        $(
            #[test]
            fn $check() {
                $crate::conformance::$check(&$subject);
            }
        )*
    };
}
