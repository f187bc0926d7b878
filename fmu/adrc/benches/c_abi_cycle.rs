//! One lockstep cycle through the C ABI of the controller FMU, from Rust:
//! fmi2SetReal(theta1, theta2) + fmi2GetReal(tau1) + fmi2DoStep(1 ms), twice:
//!
//! - `fmu_c_abi_set_get_dostep_1ms`: through fmu-import's `Instance` (fmi-sys'
//!   binding, and the importer's status check with its log bookkeeping), as the
//!   project's own FMU link calls it. Target: ≤ 300 ns.
//! - `fmu_c_abi_raw_set_get_dostep_1ms`: the three exported functions called
//!   through their pointers, each status compared with fmi2OK, as a C master (and
//!   the C harness that compares the FMU with Reference-FMUs' Feedthrough) calls
//!   them: the FMU's own cost. Target (issue 11): ≤ 60 ns.
//!
//! `cargo bench -p fmu-adrc --bench c_abi_cycle` (loads this package's release
//! cdylib, laid out as an unpacked FMU).

use std::f64::consts::FRAC_PI_2;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use fmu_import::fmi2;

fn unpacked_fmu() -> tempfile::TempDir {
    let exe = std::env::current_exe().unwrap();
    let deps = exe.parent().unwrap();
    let so = deps.join("libPendubotADRC.so");
    let md = fmu_models::controller::description();
    fmu_import::unpacked_from_library(&modeldesc::xml::write(&md), md.model_identifier, &so).unwrap()
}

fn cycle(c: &mut Criterion) {
    let dir = unpacked_fmu();
    let fmu = fmu_import::Fmu::load(dir.path()).unwrap();
    let mut inst = fmu.instantiate("bench", false).unwrap();
    inst.setup_experiment(0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let inputs = [fmu.real_vr("theta1").unwrap(), fmu.real_vr("theta2").unwrap()];
    let tau1 = [fmu.real_vr("tau1").unwrap()];
    let mut k: u64 = 0;
    let mut tau = [0.0];
    c.bench_function("fmu_c_abi_set_get_dostep_1ms", |b| {
        b.iter(|| {
            let t = adrc::sample_instant(k, 1e-3);
            let x = 1e-3 * (k % 1000) as f64;
            inst.set_real(&inputs, &[FRAC_PI_2 + x, -x]).unwrap();
            inst.get_real(&tau1, &mut tau).unwrap();
            inst.do_step(t, 1e-3).unwrap();
            k += 1;
            black_box(tau[0])
        })
    });
}

/// The exported functions the cycle calls, by their pointers.
struct Raw {
    set_real: unsafe extern "C" fn(fmi2::fmi2Component, *const u32, usize, *const f64) -> fmi2::fmi2Status,
    get_real: unsafe extern "C" fn(fmi2::fmi2Component, *const u32, usize, *mut f64) -> fmi2::fmi2Status,
    do_step: unsafe extern "C" fn(fmi2::fmi2Component, f64, f64, fmi2::fmi2Boolean) -> fmi2::fmi2Status,
    /// Keeps the library loaded (the importer's handle to the same path).
    _library: libloading::Library,
}

impl Raw {
    fn load(so: &std::path::Path) -> Self {
        // SAFETY: the FMU's own library, already loaded by the importer (dlopen
        // of the same path gives the same handle); the types are FMI 2.0's.
        unsafe {
            let library = libloading::Library::new(so).unwrap();
            Self {
                set_real: *library.get(b"fmi2SetReal\0").unwrap(),
                get_real: *library.get(b"fmi2GetReal\0").unwrap(),
                do_step: *library.get(b"fmi2DoStep\0").unwrap(),
                _library: library,
            }
        }
    }
}

fn raw_cycle(c: &mut Criterion) {
    let dir = unpacked_fmu();
    let fmu = fmu_import::Fmu::load(dir.path()).unwrap();
    let mut inst = fmu.instantiate("bench-raw", false).unwrap();
    inst.setup_experiment(0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let raw = Raw::load(&dir.path().join("binaries/linux64/PendubotADRC.so"));
    let component = inst.component();
    let inputs = [fmu.real_vr("theta1").unwrap(), fmu.real_vr("theta2").unwrap()];
    let tau1 = [fmu.real_vr("tau1").unwrap()];
    let ok = fmi2::fmi2Status_fmi2OK;
    let mut k: u64 = 0;
    let mut tau = [0.0];
    c.bench_function("fmu_c_abi_raw_set_get_dostep_1ms", |b| {
        b.iter(|| {
            let t = adrc::sample_instant(k, 1e-3);
            let x = 1e-3 * (k % 1000) as f64;
            let theta = [FRAC_PI_2 + x, -x];
            // SAFETY: a live instance of this library; arrays of the stated length.
            unsafe {
                assert_eq!((raw.set_real)(component, inputs.as_ptr(), 2, theta.as_ptr()), ok);
                assert_eq!((raw.get_real)(component, tau1.as_ptr(), 1, tau.as_mut_ptr()), ok);
                assert_eq!((raw.do_step)(component, t, 1e-3, fmi2::fmi2True as i32), ok);
            }
            k += 1;
            black_box(tau[0])
        })
    });
    drop(inst);
}

criterion_group!(benches, cycle, raw_cycle);
criterion_main!(benches);
