//! The exported C functions, defined once for every model.

/// Exports the 34 fmi2 functions of the common and Co-Simulation API over the
/// model type given, with the official C types of fmi-sys (each function is also
/// checked against fmi-sys' `fmi2…TYPE`). Use it once, in the crate root of a
/// `cdylib`: `fmu_export::export_fmi2!(MyModel);`.
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        #[allow(unused_imports)]
        use $crate::fmi2::{
            fmi2Boolean, fmi2Byte, fmi2CallbackFunctions, fmi2Component, fmi2FMUstate, fmi2Integer, fmi2Real,
            fmi2Status, fmi2StatusKind, fmi2String, fmi2Type, fmi2ValueReference,
        };
        /// `fmi2GetTypesPlatform` of FMI 2.0 (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub extern "C" fn fmi2GetTypesPlatform() -> *const ::std::ffi::c_char {
            $crate::api::get_types_platform()
        }
        const _: $crate::fmi2::fmi2GetTypesPlatformTYPE = Some(fmi2GetTypesPlatform);
        /// `fmi2GetVersion` of FMI 2.0 (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub extern "C" fn fmi2GetVersion() -> *const ::std::ffi::c_char {
            $crate::api::get_version()
        }
        const _: $crate::fmi2::fmi2GetVersionTYPE = Some(fmi2GetVersion);
        /// `fmi2SetDebugLogging` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetDebugLogging(
            c: fmi2Component,
            logging_on: fmi2Boolean,
            n: usize,
            categories: *const fmi2String,
        ) -> fmi2Status {
            unsafe { $crate::api::set_debug_logging::<$model>(c, logging_on, n, categories) }
        }
        const _: $crate::fmi2::fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);
        /// `fmi2Instantiate` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2Instantiate(
            instance_name: fmi2String,
            fmu_type: fmi2Type,
            guid: fmi2String,
            resource_location: fmi2String,
            functions: *const fmi2CallbackFunctions,
            visible: fmi2Boolean,
            logging_on: fmi2Boolean,
        ) -> fmi2Component {
            unsafe {
                $crate::api::instantiate::<$model>(
                    instance_name,
                    fmu_type,
                    guid,
                    resource_location,
                    functions,
                    visible,
                    logging_on,
                )
            }
        }
        const _: $crate::fmi2::fmi2InstantiateTYPE = Some(fmi2Instantiate);
        /// `fmi2FreeInstance` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
            unsafe { $crate::api::free_instance::<$model>(c) }
        }
        const _: $crate::fmi2::fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);
        /// `fmi2SetupExperiment` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetupExperiment(
            c: fmi2Component,
            tolerance_defined: fmi2Boolean,
            tolerance: fmi2Real,
            start_time: fmi2Real,
            stop_time_defined: fmi2Boolean,
            stop_time: fmi2Real,
        ) -> fmi2Status {
            unsafe {
                $crate::api::setup_experiment::<$model>(
                    c,
                    tolerance_defined,
                    tolerance,
                    start_time,
                    stop_time_defined,
                    stop_time,
                )
            }
        }
        const _: $crate::fmi2::fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);
        /// `fmi2EnterInitializationMode` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
            unsafe { $crate::api::enter_initialization_mode::<$model>(c) }
        }
        const _: $crate::fmi2::fmi2EnterInitializationModeTYPE = Some(fmi2EnterInitializationMode);
        /// `fmi2ExitInitializationMode` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
            unsafe { $crate::api::exit_initialization_mode::<$model>(c) }
        }
        const _: $crate::fmi2::fmi2ExitInitializationModeTYPE = Some(fmi2ExitInitializationMode);
        /// `fmi2Terminate` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
            unsafe { $crate::api::terminate::<$model>(c) }
        }
        const _: $crate::fmi2::fmi2TerminateTYPE = Some(fmi2Terminate);
        /// `fmi2Reset` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
            unsafe { $crate::api::reset::<$model>(c) }
        }
        const _: $crate::fmi2::fmi2ResetTYPE = Some(fmi2Reset);
        /// `fmi2GetReal` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetReal(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *mut fmi2Real,
        ) -> fmi2Status {
            unsafe { $crate::api::get_real::<$model>(c, vr, n, value) }
        }
        const _: $crate::fmi2::fmi2GetRealTYPE = Some(fmi2GetReal);
        /// `fmi2GetInteger` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetInteger(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *mut fmi2Integer,
        ) -> fmi2Status {
            unsafe { $crate::api::get_integer::<$model>(c, vr, n, value) }
        }
        const _: $crate::fmi2::fmi2GetIntegerTYPE = Some(fmi2GetInteger);
        /// `fmi2GetBoolean` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetBoolean(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *mut fmi2Boolean,
        ) -> fmi2Status {
            unsafe { $crate::api::get_boolean::<$model>(c, vr, n, value) }
        }
        const _: $crate::fmi2::fmi2GetBooleanTYPE = Some(fmi2GetBoolean);
        /// `fmi2GetString` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetString(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *mut fmi2String,
        ) -> fmi2Status {
            unsafe { $crate::api::get_string::<$model>(c, vr, n, value) }
        }
        const _: $crate::fmi2::fmi2GetStringTYPE = Some(fmi2GetString);
        /// `fmi2SetReal` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetReal(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *const fmi2Real,
        ) -> fmi2Status {
            unsafe { $crate::api::set_real::<$model>(c, vr, n, value) }
        }
        const _: $crate::fmi2::fmi2SetRealTYPE = Some(fmi2SetReal);
        /// `fmi2SetInteger` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetInteger(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *const fmi2Integer,
        ) -> fmi2Status {
            unsafe { $crate::api::set_integer::<$model>(c, vr, n, value) }
        }
        const _: $crate::fmi2::fmi2SetIntegerTYPE = Some(fmi2SetInteger);
        /// `fmi2SetBoolean` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetBoolean(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *const fmi2Boolean,
        ) -> fmi2Status {
            unsafe { $crate::api::set_boolean::<$model>(c, vr, n, value) }
        }
        const _: $crate::fmi2::fmi2SetBooleanTYPE = Some(fmi2SetBoolean);
        /// `fmi2SetString` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetString(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *const fmi2String,
        ) -> fmi2Status {
            unsafe { $crate::api::set_string::<$model>(c, vr, n, value) }
        }
        const _: $crate::fmi2::fmi2SetStringTYPE = Some(fmi2SetString);
        /// `fmi2GetFMUstate` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
            unsafe { $crate::api::get_fmu_state::<$model>(c, state) }
        }
        const _: $crate::fmi2::fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);
        /// `fmi2SetFMUstate` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
            unsafe { $crate::api::set_fmu_state::<$model>(c, state) }
        }
        const _: $crate::fmi2::fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);
        /// `fmi2FreeFMUstate` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
            unsafe { $crate::api::free_fmu_state::<$model>(c, state) }
        }
        const _: $crate::fmi2::fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);
        /// `fmi2SerializedFMUstateSize` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
            c: fmi2Component,
            state: fmi2FMUstate,
            size: *mut usize,
        ) -> fmi2Status {
            unsafe { $crate::api::serialized_fmu_state_size::<$model>(c, state, size) }
        }
        const _: $crate::fmi2::fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);
        /// `fmi2SerializeFMUstate` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SerializeFMUstate(
            c: fmi2Component,
            state: fmi2FMUstate,
            bytes: *mut fmi2Byte,
            size: usize,
        ) -> fmi2Status {
            unsafe { $crate::api::serialize_fmu_state::<$model>(c, state, bytes, size) }
        }
        const _: $crate::fmi2::fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);
        /// `fmi2DeSerializeFMUstate` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
            c: fmi2Component,
            bytes: *const fmi2Byte,
            size: usize,
            state: *mut fmi2FMUstate,
        ) -> fmi2Status {
            unsafe { $crate::api::deserialize_fmu_state::<$model>(c, bytes, size, state) }
        }
        const _: $crate::fmi2::fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);
        /// `fmi2GetDirectionalDerivative` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
            c: fmi2Component,
            _unknown: *const fmi2ValueReference,
            _n_unknown: usize,
            _known: *const fmi2ValueReference,
            _n_known: usize,
            _dv_known: *const fmi2Real,
            _dv_unknown: *mut fmi2Real,
        ) -> fmi2Status {
            unsafe {
                $crate::api::unsupported::<$model>(
                    c,
                    $crate::Function::GetDirectionalDerivative,
                    "providesDirectionalDerivative is false",
                )
            }
        }
        const _: $crate::fmi2::fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);
        /// `fmi2SetRealInputDerivatives` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
            c: fmi2Component,
            _vr: *const fmi2ValueReference,
            _n: usize,
            _order: *const fmi2Integer,
            _value: *const fmi2Real,
        ) -> fmi2Status {
            unsafe {
                $crate::api::unsupported::<$model>(
                    c,
                    $crate::Function::SetRealInputDerivatives,
                    "canInterpolateInputs is false: inputs are held over each step",
                )
            }
        }
        const _: $crate::fmi2::fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);
        /// `fmi2GetRealOutputDerivatives` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
            c: fmi2Component,
            _vr: *const fmi2ValueReference,
            _n: usize,
            _order: *const fmi2Integer,
            _value: *mut fmi2Real,
        ) -> fmi2Status {
            unsafe {
                $crate::api::unsupported::<$model>(
                    c,
                    $crate::Function::GetRealOutputDerivatives,
                    "maxOutputDerivativeOrder is 0",
                )
            }
        }
        const _: $crate::fmi2::fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);
        /// `fmi2DoStep` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2DoStep(
            c: fmi2Component,
            current_communication_point: fmi2Real,
            communication_step_size: fmi2Real,
            no_set_fmu_state_prior_to_current_point: fmi2Boolean,
        ) -> fmi2Status {
            unsafe {
                $crate::api::do_step::<$model>(
                    c,
                    current_communication_point,
                    communication_step_size,
                    no_set_fmu_state_prior_to_current_point,
                )
            }
        }
        const _: $crate::fmi2::fmi2DoStepTYPE = Some(fmi2DoStep);
        /// `fmi2CancelStep` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
            unsafe { $crate::api::cancel_step::<$model>(c) }
        }
        const _: $crate::fmi2::fmi2CancelStepTYPE = Some(fmi2CancelStep);
        /// `fmi2GetStatus` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetStatus(
            c: fmi2Component,
            kind: fmi2StatusKind,
            value: *mut fmi2Status,
        ) -> fmi2Status {
            unsafe {
                {
                    let _ = value;
                    $crate::api::get_status::<$model>(c, kind)
                }
            }
        }
        const _: $crate::fmi2::fmi2GetStatusTYPE = Some(fmi2GetStatus);
        /// `fmi2GetRealStatus` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetRealStatus(
            c: fmi2Component,
            kind: fmi2StatusKind,
            value: *mut fmi2Real,
        ) -> fmi2Status {
            unsafe { $crate::api::get_real_status::<$model>(c, kind, value) }
        }
        const _: $crate::fmi2::fmi2GetRealStatusTYPE = Some(fmi2GetRealStatus);
        /// `fmi2GetIntegerStatus` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetIntegerStatus(
            c: fmi2Component,
            kind: fmi2StatusKind,
            value: *mut fmi2Integer,
        ) -> fmi2Status {
            unsafe { $crate::api::get_integer_status::<$model>(c, kind, value) }
        }
        const _: $crate::fmi2::fmi2GetIntegerStatusTYPE = Some(fmi2GetIntegerStatus);
        /// `fmi2GetBooleanStatus` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetBooleanStatus(
            c: fmi2Component,
            kind: fmi2StatusKind,
            value: *mut fmi2Boolean,
        ) -> fmi2Status {
            unsafe { $crate::api::get_boolean_status::<$model>(c, kind, value) }
        }
        const _: $crate::fmi2::fmi2GetBooleanStatusTYPE = Some(fmi2GetBooleanStatus);
        /// `fmi2GetStringStatus` of FMI 2.0 (see `fmu_export::api`).
        ///
        /// # Safety
        /// The caller keeps the FMI 2.0 rules (see `fmu_export::api`).
        #[no_mangle]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetStringStatus(
            c: fmi2Component,
            kind: fmi2StatusKind,
            value: *mut fmi2String,
        ) -> fmi2Status {
            unsafe { $crate::api::get_string_status::<$model>(c, kind, value) }
        }
        const _: $crate::fmi2::fmi2GetStringStatusTYPE = Some(fmi2GetStringStatus);
    };
}
