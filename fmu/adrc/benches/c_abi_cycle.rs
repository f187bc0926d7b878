//! One lockstep cycle through the C ABI of the controller FMU, from Rust:
//! fmi2SetReal(theta1, theta2) + fmi2GetReal(tau1) + fmi2DoStep(1 ms), with the
//! library loaded by fmi-host (libloading, fmi-sys' binding). Target: ≤ 300 ns.
//!
//! `cargo bench -p fmu-adrc --bench c_abi_cycle` (loads this package's release
//! cdylib, laid out as an unpacked FMU).

use std::f64::consts::FRAC_PI_2;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};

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

criterion_group!(benches, cycle);
criterion_main!(benches);
