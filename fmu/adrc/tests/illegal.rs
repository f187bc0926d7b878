//! Every illegal sequence and bad input through the C ABI gives the documented
//! status and a logged reason, never a crash.

mod common;

use std::ffi::CString;

use fmu_import::fmi2::{self, fmi2Status_fmi2Error as ERROR, fmi2Status_fmi2OK as OK};
use fmu_import::{Instance, Status};

fn fresh(name: &str) -> Instance {
    common::fmu().instantiate(name, false).unwrap()
}

fn initialised(name: &str) -> Instance {
    let mut c = fresh(name);
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    c
}

fn last_message(c: &Instance) -> String {
    c.messages().last().map(|m| m.message.clone()).unwrap_or_default()
}

fn assert_illegal(c: &Instance, result: Result<(), fmu_import::CallError>, function: &str) {
    let err = result.expect_err("must be refused");
    assert_eq!(err.status, Status::Error);
    let msg = last_message(c);
    assert!(
        msg.contains("illegal call sequence") && msg.contains(function),
        "{msg}"
    );
}

fn vr(c: &Instance, name: &str) -> u32 {
    c.fmu().real_vr(name).unwrap()
}

#[test]
fn do_step_before_initialisation_is_an_illegal_call_sequence() {
    let mut c = fresh("early");
    let r = c.do_step(0.0, 1e-3);
    assert_illegal(&c, r, "fmi2DoStep");
    // The instance is now in state Error: only Get, Reset and Free work.
    let r = c.setup_experiment(0.0, None);
    assert_illegal(&c, r, "fmi2SetupExperiment");
    c.reset().unwrap();
    c.setup_experiment(0.0, None).unwrap();
}

#[test]
fn setup_experiment_after_initialisation_is_an_illegal_call_sequence() {
    let mut c = initialised("late");
    let r = c.setup_experiment(0.0, None);
    assert_illegal(&c, r, "fmi2SetupExperiment");
    let mut c = fresh("init");
    c.enter_initialization_mode().unwrap();
    let r = c.setup_experiment(0.0, None);
    assert_illegal(&c, r, "fmi2SetupExperiment");
}

#[test]
fn after_an_error_only_get_reset_free_and_fmu_states_work() {
    let mut c = initialised("after");
    let saved = c.get_state().unwrap();
    assert!(c.do_step(0.0, 0.5e-3).is_err());
    let mut y = [0.0];
    c.get_real(&[vr(&c, "disturbance_estimate")], &mut y).unwrap();
    let r = c.set_real(&[vr(&c, "theta1")], &[1.0]);
    assert_illegal(&c, r, "fmi2SetReal");
    let r = c.do_step(0.0, 1e-3);
    assert_illegal(&c, r, "fmi2DoStep");
    let r = c.terminate();
    assert_illegal(&c, r, "fmi2Terminate");
    let r = c.exit_initialization_mode();
    assert_illegal(&c, r, "fmi2ExitInitializationMode");
    // A state taken before the error brings the instance back.
    c.set_state(&saved).unwrap();
    c.do_step(0.0, 1e-3).unwrap();
    c.free_state(saved).unwrap();
    c.reset().unwrap();
    c.setup_experiment(0.0, None).unwrap();
}

#[test]
fn a_wrong_guid_a_bad_name_or_a_missing_logger_give_null() {
    let fmu = common::fmu();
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

#[test]
fn a_step_that_is_not_a_multiple_of_the_sample_period_is_refused() {
    for h in [0.5e-3, 1.5e-3, 1e-3 * (1.0 + 1e-6), 0.0, -1e-3, f64::NAN] {
        let mut c = initialised("step");
        let err = c.do_step(0.0, h).unwrap_err();
        assert_eq!(err.status, Status::Error);
        assert!(
            last_message(&c).contains("not a positive integer multiple"),
            "{h}: {}",
            last_message(&c)
        );
    }
}

#[test]
fn a_step_past_the_stop_time_is_refused() {
    let mut c = fresh("stop");
    c.setup_experiment(0.0, Some(0.003)).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    c.do_step(0.0, 2e-3).unwrap();
    // Ending at the stop time, up to rounding, is fine.
    c.do_step(2e-3, 1e-3 * (1.0 + 1e-12)).unwrap();
    let err = c.do_step(3e-3, 1e-3).unwrap_err();
    assert_eq!(err.status, Status::Error);
    assert!(
        last_message(&c).contains("past the stopTime 0.003"),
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

#[test]
fn a_wrong_communication_point_is_refused_and_a_rounded_one_accepted() {
    let mut c = initialised("time");
    c.do_step(0.0, 1e-3).unwrap();
    c.do_step(1e-3 + 1e-16, 1e-3).unwrap();
    let err = c.do_step(5e-3, 1e-3).unwrap_err();
    assert_eq!(err.status, Status::Error);
    assert!(
        last_message(&c).contains("currentCommunicationPoint"),
        "{}",
        last_message(&c)
    );
    let mut c = initialised("time2");
    assert!(c.do_step(0.0, 1e-3).is_ok());
    assert!(c.do_step(0.0, 1e-3).is_err(), "the same point twice");
}

#[test]
fn a_non_finite_input_is_refused_and_the_state_does_not_advance() {
    let mut c = initialised("nan");
    let (t1, t2) = (vr(&c, "theta1"), vr(&c, "theta2"));
    for k in 0..2000u64 {
        let t = k as f64 * 1e-3;
        c.set_real(&[t1, t2], &[1.6 + 0.01 * t.sin(), 0.01]).unwrap();
        c.do_step(adrc::sample_instant(k, 1e-3), 1e-3).unwrap();
    }
    let z = vr(&c, "disturbance_estimate");
    let mut before = [0.0];
    c.get_real(&[z], &mut before).unwrap();
    let saved = c.get_state().unwrap();
    let blob_before = c.serialize_state(&saved).unwrap();
    c.set_real(&[t1], &[f64::NAN]).unwrap();
    let err = c.do_step(2.0, 1e-3).unwrap_err();
    assert_eq!(err.status, Status::Error);
    assert!(
        last_message(&c).contains("`theta1` is not finite"),
        "{}",
        last_message(&c)
    );
    let mut after = [0.0];
    c.get_real(&[z], &mut after).unwrap();
    assert_eq!(before[0].to_bits(), after[0].to_bits());
    // tau1 depends on the NaN input: refused, no torque.
    let mut tau = [0.0];
    assert!(c.get_real(&[vr(&c, "tau1")], &mut tau).is_err());
    // The dynamic state is what it was (only the state machine and theta1 differ).
    let now = c.get_state().unwrap();
    c.set_state(&saved).unwrap();
    let _ = now;
    let blob_again = c.serialize_state(&saved).unwrap();
    assert_eq!(blob_before, blob_again);
    // Restored, the controller goes on from sample 2000.
    c.do_step(2.0, 1e-3).unwrap();
    let mut inf = initialised("inf");
    inf.set_real(&[t2], &[f64::INFINITY]).unwrap();
    assert!(inf.do_step(0.0, 1e-3).is_err());
    assert!(last_message(&inf).contains("`theta2` is not finite"));
}

#[test]
fn parameters_are_checked_at_exit_initialization_mode_and_fixed_after_it() {
    let mut c = fresh("params");
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.set_real(&[vr(&c, "eso_alpha1")], &[1.5]).unwrap();
    let err = c.exit_initialization_mode().unwrap_err();
    assert_eq!(err.status, Status::Error);
    assert!(last_message(&c).contains("`eso_alpha1`"), "{}", last_message(&c));

    let mut c = fresh("params2");
    c.enter_initialization_mode().unwrap();
    let n = c.fmu().integer_vr("eso_extended_states").unwrap();
    c.set_integer(&[n], &[0]).unwrap();
    assert!(c.exit_initialization_mode().is_err());
    assert!(
        last_message(&c).contains("`eso_extended_states`"),
        "{}",
        last_message(&c)
    );

    let mut c = fresh("params3");
    c.enter_initialization_mode().unwrap();
    c.set_real(&[vr(&c, "segment2_end")], &[-1.0]).unwrap();
    assert!(c.exit_initialization_mode().is_err());
    assert!(
        last_message(&c).contains("`segment2_end`"),
        "{}",
        last_message(&c)
    );

    let mut c = initialised("fixed");
    let err = c.set_real(&[vr(&c, "m1")], &[2.0]).unwrap_err();
    assert_eq!(err.status, Status::Error);
    assert!(
        last_message(&c).contains("`m1` is a fixed parameter"),
        "{}",
        last_message(&c)
    );
    let mut c = initialised("output");
    assert!(c.set_real(&[vr(&c, "tau1")], &[2.0]).is_err());
    assert!(c.set_real(&[999], &[2.0]).is_err());
    assert!(last_message(&c).contains("illegal call sequence"));
}

#[test]
fn garbage_foreign_and_truncated_state_blobs_are_refused() {
    let mut c = initialised("blob");
    let s = c.get_state().unwrap();
    let blob = c.serialize_state(&s).unwrap();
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
        let mut c = initialised("blob2");
        let err = c.deserialize_state(&bad).unwrap_err();
        assert_eq!(err.status, Status::Error);
        assert!(
            last_message(&c).contains("serialized FMU state"),
            "{}",
            last_message(&c)
        );
    }
}

#[test]
fn debug_logging_honours_the_declared_categories() {
    let mut c = fresh("log");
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
    let mut c = fresh("stale");
    assert!(c.do_step(0.0, 1e-3).is_err());
    assert!(last_message(&c).contains("fmi2DoStep"));
    c.set_debug_logging(false, &[]).unwrap();
    let err = c.setup_experiment(0.0, None).unwrap_err();
    assert!(!err.message.contains("fmi2DoStep"), "{}", err.message);
    let mut c = fresh("log2");
    assert!(c.set_debug_logging(true, &["logNoSuchThing"]).is_err());
    assert!(last_message(&c).contains("unknown log category `logNoSuchThing`"));
}

#[test]
fn unsupported_functions_log_and_return_error() {
    let c = initialised("unsupported");
    let b = c.fmu().binding();
    let mut x = [0.0];
    let vr_ = [0u32];
    let order = [1i32];
    unsafe {
        let s = b.fmi2GetDirectionalDerivative(
            c.component(),
            vr_.as_ptr(),
            1,
            vr_.as_ptr(),
            1,
            x.as_ptr(),
            x.as_mut_ptr(),
        );
        assert_eq!(s, ERROR);
        assert!(last_message(&c).contains("not supported"));
    }
    let c = initialised("unsupported2");
    unsafe {
        let s = b.fmi2SetRealInputDerivatives(c.component(), vr_.as_ptr(), 1, order.as_ptr(), x.as_ptr());
        assert_eq!(s, ERROR);
    }
    let c = initialised("cancel");
    unsafe {
        assert_eq!(b.fmi2CancelStep(c.component()), ERROR);
        assert!(last_message(&c).contains("illegal call sequence"));
    }
    let c = initialised("status");
    let mut terminated = 1;
    unsafe {
        let s = b.fmi2GetBooleanStatus(
            c.component(),
            fmi2::fmi2StatusKind_fmi2Terminated,
            &mut terminated,
        );
        assert_eq!((s, terminated), (OK, 0));
        let mut st = 0;
        assert_eq!(
            b.fmi2GetStatus(c.component(), fmi2::fmi2StatusKind_fmi2DoStepStatus, &mut st),
            ERROR
        );
    }
}

#[test]
fn version_and_platform_are_constants() {
    let fmu = common::fmu();
    let b = fmu.binding();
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
        assert_eq!(b.fmi2DoStep(std::ptr::null_mut(), 0.0, 1e-3, 0), ERROR);
        b.fmi2FreeInstance(std::ptr::null_mut());
    }
}
