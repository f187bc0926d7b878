//! One instance of a loaded FMU, and its calls.

use std::ffi::{c_char, CString};
use std::sync::Arc;

use crate::fmi2;
use crate::load::Fmu;
use crate::log::{fmi_host_logger, LogMessage, Sink};

/// The status of an fmi2 call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// fmi2OK.
    Ok,
    /// fmi2Warning.
    Warning,
    /// fmi2Discard.
    Discard,
    /// fmi2Error.
    Error,
    /// fmi2Fatal.
    Fatal,
    /// fmi2Pending.
    Pending,
    /// A value outside the enumeration.
    Unknown(u32),
}

impl From<fmi2::fmi2Status> for Status {
    fn from(s: fmi2::fmi2Status) -> Self {
        match s {
            fmi2::fmi2Status_fmi2OK => Status::Ok,
            fmi2::fmi2Status_fmi2Warning => Status::Warning,
            fmi2::fmi2Status_fmi2Discard => Status::Discard,
            fmi2::fmi2Status_fmi2Error => Status::Error,
            fmi2::fmi2Status_fmi2Fatal => Status::Fatal,
            fmi2::fmi2Status_fmi2Pending => Status::Pending,
            other => Status::Unknown(other),
        }
    }
}

/// A call that did not return fmi2OK or fmi2Warning.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{function} returned {status:?}: {message}")]
pub struct CallError {
    /// The function.
    pub function: &'static str,
    /// Its status.
    pub status: Status,
    /// The last message the FMU logged, if any.
    pub message: String,
}

/// A saved FMU state (fmi2FMUstate); free it with [`Instance::free_state`].
#[derive(Debug)]
pub struct State(pub fmi2::fmi2FMUstate);

/// One instance of an FMU.
pub struct Instance {
    fmu: Arc<Fmu>,
    c: fmi2::fmi2Component,
    // Boxed: their addresses are given to the FMU, which may keep them.
    _callbacks: Box<fmi2::fmi2CallbackFunctions>,
    sink: Box<Sink>,
    /// The sink's message count at the last [`Instance::check`]: an error is
    /// reported with the FMU's last message only if it logged one since.
    checked: std::cell::Cell<usize>,
}

// An instance is used from one thread at a time (FMI 2.0); it may move between
// threads.
unsafe impl Send for Instance {}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance").field("fmu", &self.fmu).finish()
    }
}

impl Fmu {
    /// fmi2Instantiate as Co-Simulation with the FMU's own GUID.
    pub fn instantiate(self: &Arc<Self>, name: &str, logging_on: bool) -> Result<Instance, CallError> {
        let guid = self.description().guid.clone();
        Instance::new(
            self.clone(),
            Some(name),
            Some(&guid),
            Some("file:///"),
            logging_on,
            false,
        )
    }
}

impl Instance {
    /// fmi2Instantiate with every argument chosen (`None` passes NULL); `echo`
    /// also prints each logged message on stderr.
    pub fn new(
        fmu: Arc<Fmu>,
        name: Option<&str>,
        guid: Option<&str>,
        resource_location: Option<&str>,
        logging_on: bool,
        echo: bool,
    ) -> Result<Self, CallError> {
        Self::new_of_type(
            fmu,
            fmi2::fmi2Type_fmi2CoSimulation,
            name,
            guid,
            resource_location,
            logging_on,
            echo,
        )
    }

    /// As [`Instance::new`], with the `fmuType` argument chosen too (to check that
    /// an FMU refuses a type it does not implement).
    pub fn new_of_type(
        fmu: Arc<Fmu>,
        fmu_type: fmi2::fmi2Type,
        name: Option<&str>,
        guid: Option<&str>,
        resource_location: Option<&str>,
        logging_on: bool,
        echo: bool,
    ) -> Result<Self, CallError> {
        let cstring = |s: Option<&str>| s.map(|s| CString::new(s).expect("no NUL"));
        let (name_c, guid_c, res_c) = (cstring(name), cstring(guid), cstring(resource_location));
        let ptr = |s: &Option<CString>| s.as_ref().map_or(std::ptr::null(), |s| s.as_ptr());
        let sink = Box::new(Sink {
            echo,
            ..Sink::default()
        });
        let callbacks = Box::new(fmi2::fmi2CallbackFunctions {
            logger: Some(fmi_host_logger),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*sink as *const Sink as *mut std::ffi::c_void,
        });
        // SAFETY: all strings are NUL-terminated or NULL; the callbacks and the
        // sink outlive the instance.
        let c = unsafe {
            fmu.binding.fmi2Instantiate(
                ptr(&name_c),
                fmu_type,
                ptr(&guid_c),
                ptr(&res_c),
                &*callbacks,
                fmi2::fmi2False as i32,
                logging_on as i32,
            )
        };
        if c.is_null() {
            let message = sink
                .messages
                .lock()
                .ok()
                .and_then(|m| m.last().map(|m| m.message.clone()))
                .unwrap_or_default();
            return Err(CallError {
                function: "fmi2Instantiate",
                status: Status::Error,
                message,
            });
        }
        Ok(Self {
            fmu,
            c,
            _callbacks: callbacks,
            checked: std::cell::Cell::new(sink.count.load(std::sync::atomic::Ordering::Relaxed)),
            sink,
        })
    }

    /// The FMU.
    pub fn fmu(&self) -> &Arc<Fmu> {
        &self.fmu
    }

    /// The raw component, for calls this type does not wrap.
    pub fn component(&self) -> fmi2::fmi2Component {
        self.c
    }

    /// Everything the FMU has logged so far.
    pub fn messages(&self) -> Vec<LogMessage> {
        self.sink.messages.lock().map(|m| m.clone()).unwrap_or_default()
    }

    /// Forgets the logged messages.
    pub fn clear_messages(&self) {
        if let Ok(mut m) = self.sink.messages.lock() {
            m.clear();
        }
    }

    /// `Ok` for fmi2OK and fmi2Warning, otherwise the status with the message the
    /// FMU logged for this call (its last one since the previous check), or a note
    /// that it logged none rather than an older, unrelated message.
    #[inline]
    pub fn check(&self, function: &'static str, status: fmi2::fmi2Status) -> Result<(), CallError> {
        let count = self.sink.count.load(std::sync::atomic::Ordering::Relaxed);
        let logged = count != self.checked.replace(count);
        match Status::from(status) {
            Status::Ok | Status::Warning => Ok(()),
            status => Err(CallError {
                function,
                status,
                message: logged
                    .then(|| {
                        self.sink
                            .messages
                            .lock()
                            .ok()
                            .and_then(|m| m.last().map(|m| m.message.clone()))
                    })
                    .flatten()
                    .unwrap_or_else(|| "(the FMU logged no message for this call)".into()),
            }),
        }
    }

    /// fmi2SetDebugLogging.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), CallError> {
        let owned: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c).expect("no NUL"))
            .collect();
        let ptrs: Vec<*const c_char> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: a live instance; `ptrs` holds `len` NUL-terminated strings.
        let s = unsafe {
            self.fmu
                .binding
                .fmi2SetDebugLogging(self.c, on as i32, ptrs.len(), ptrs.as_ptr())
        };
        self.check("fmi2SetDebugLogging", s)
    }

    /// fmi2SetupExperiment (no tolerance).
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<(), CallError> {
        // SAFETY: a live instance.
        let s = unsafe {
            self.fmu.binding.fmi2SetupExperiment(
                self.c,
                0,
                0.0,
                start,
                stop.is_some() as i32,
                stop.unwrap_or(0.0),
            )
        };
        self.check("fmi2SetupExperiment", s)
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> Result<(), CallError> {
        // SAFETY: a live instance.
        let s = unsafe { self.fmu.binding.fmi2EnterInitializationMode(self.c) };
        self.check("fmi2EnterInitializationMode", s)
    }

    /// fmi2ExitInitializationMode.
    pub fn exit_initialization_mode(&mut self) -> Result<(), CallError> {
        // SAFETY: a live instance.
        let s = unsafe { self.fmu.binding.fmi2ExitInitializationMode(self.c) };
        self.check("fmi2ExitInitializationMode", s)
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Result<(), CallError> {
        // SAFETY: a live instance.
        let s = unsafe { self.fmu.binding.fmi2Terminate(self.c) };
        self.check("fmi2Terminate", s)
    }

    /// fmi2Reset.
    pub fn reset(&mut self) -> Result<(), CallError> {
        // SAFETY: a live instance.
        let s = unsafe { self.fmu.binding.fmi2Reset(self.c) };
        self.check("fmi2Reset", s)
    }

    /// fmi2SetReal.
    #[inline]
    pub fn set_real(&mut self, vr: &[u32], value: &[f64]) -> Result<(), CallError> {
        assert_eq!(vr.len(), value.len());
        // SAFETY: a live instance; both slices have `len` elements.
        let s = unsafe {
            self.fmu
                .binding
                .fmi2SetReal(self.c, vr.as_ptr(), vr.len(), value.as_ptr())
        };
        self.check("fmi2SetReal", s)
    }

    /// fmi2GetReal.
    #[inline]
    pub fn get_real(&mut self, vr: &[u32], value: &mut [f64]) -> Result<(), CallError> {
        assert_eq!(vr.len(), value.len());
        // SAFETY: as for set_real.
        let s = unsafe {
            self.fmu
                .binding
                .fmi2GetReal(self.c, vr.as_ptr(), vr.len(), value.as_mut_ptr())
        };
        self.check("fmi2GetReal", s)
    }

    /// fmi2SetInteger.
    pub fn set_integer(&mut self, vr: &[u32], value: &[i32]) -> Result<(), CallError> {
        assert_eq!(vr.len(), value.len());
        // SAFETY: as for set_real.
        let s = unsafe {
            self.fmu
                .binding
                .fmi2SetInteger(self.c, vr.as_ptr(), vr.len(), value.as_ptr())
        };
        self.check("fmi2SetInteger", s)
    }

    /// fmi2GetInteger.
    pub fn get_integer(&mut self, vr: &[u32], value: &mut [i32]) -> Result<(), CallError> {
        assert_eq!(vr.len(), value.len());
        // SAFETY: as for set_real.
        let s = unsafe {
            self.fmu
                .binding
                .fmi2GetInteger(self.c, vr.as_ptr(), vr.len(), value.as_mut_ptr())
        };
        self.check("fmi2GetInteger", s)
    }

    /// fmi2SetBoolean.
    pub fn set_boolean(&mut self, vr: &[u32], value: &[bool]) -> Result<(), CallError> {
        assert_eq!(vr.len(), value.len());
        let v: Vec<i32> = value.iter().map(|b| *b as i32).collect();
        // SAFETY: as for set_real.
        let s = unsafe {
            self.fmu
                .binding
                .fmi2SetBoolean(self.c, vr.as_ptr(), vr.len(), v.as_ptr())
        };
        self.check("fmi2SetBoolean", s)
    }

    /// fmi2GetBoolean.
    pub fn get_boolean(&mut self, vr: &[u32], value: &mut [bool]) -> Result<(), CallError> {
        assert_eq!(vr.len(), value.len());
        let mut v = vec![0i32; vr.len()];
        // SAFETY: as for set_real.
        let s = unsafe {
            self.fmu
                .binding
                .fmi2GetBoolean(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr())
        };
        for (out, x) in value.iter_mut().zip(v) {
            *out = x != 0;
        }
        self.check("fmi2GetBoolean", s)
    }

    /// fmi2DoStep.
    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), CallError> {
        // SAFETY: a live instance.
        let s = unsafe { self.fmu.binding.fmi2DoStep(self.c, t, h, fmi2::fmi2True as i32) };
        self.check("fmi2DoStep", s)
    }

    /// fmi2GetFMUstate into a new state.
    pub fn get_state(&mut self) -> Result<State, CallError> {
        let mut state: fmi2::fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: a live instance; `state` is NULL, so the FMU allocates.
        let s = unsafe { self.fmu.binding.fmi2GetFMUstate(self.c, &mut state) };
        self.check("fmi2GetFMUstate", s).map(|_| State(state))
    }

    /// fmi2SetFMUstate.
    pub fn set_state(&mut self, state: &State) -> Result<(), CallError> {
        // SAFETY: a live instance and a state of this FMU.
        let s = unsafe { self.fmu.binding.fmi2SetFMUstate(self.c, state.0) };
        self.check("fmi2SetFMUstate", s)
    }

    /// fmi2FreeFMUstate.
    pub fn free_state(&mut self, mut state: State) -> Result<(), CallError> {
        // SAFETY: a live instance and a state of this FMU.
        let s = unsafe { self.fmu.binding.fmi2FreeFMUstate(self.c, &mut state.0) };
        self.check("fmi2FreeFMUstate", s)
    }

    /// fmi2SerializedFMUstateSize then fmi2SerializeFMUstate.
    pub fn serialize_state(&mut self, state: &State) -> Result<Vec<u8>, CallError> {
        let mut size = 0usize;
        // SAFETY: a live instance and a state of this FMU.
        let s = unsafe {
            self.fmu
                .binding
                .fmi2SerializedFMUstateSize(self.c, state.0, &mut size)
        };
        self.check("fmi2SerializedFMUstateSize", s)?;
        let mut bytes = vec![0u8; size];
        // SAFETY: `bytes` has `size` bytes.
        let s = unsafe {
            self.fmu
                .binding
                .fmi2SerializeFMUstate(self.c, state.0, bytes.as_mut_ptr() as *mut c_char, size)
        };
        self.check("fmi2SerializeFMUstate", s).map(|_| bytes)
    }

    /// fmi2DeSerializeFMUstate into a new state.
    pub fn deserialize_state(&mut self, bytes: &[u8]) -> Result<State, CallError> {
        let mut state: fmi2::fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: `bytes` has `len` bytes.
        let s = unsafe {
            self.fmu.binding.fmi2DeSerializeFMUstate(
                self.c,
                bytes.as_ptr() as *const c_char,
                bytes.len(),
                &mut state,
            )
        };
        self.check("fmi2DeSerializeFMUstate", s).map(|_| State(state))
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: the instance is live and freed once.
        unsafe { self.fmu.binding.fmi2FreeInstance(self.c) };
    }
}
