//! One conformance test: the paper's experiment (50 s, the two pushes on link 2)
//! through every face of the controller gives the in-process trace to the bit,
//! for each variant of the controller (the paper's, `preview` and `replanning`;
//! `replanning` on a plant with joint-2 Coulomb friction, so that its plan through
//! stick and slip and its replans go through every face, and on one with viscous
//! friction, so that its tracker built in pieces does):
//!
//! - in process ([`lockstep::InProcess`]);
//! - the controller FMU through its C ABI ([`fmu_import::ControllerFmu`]);
//! - the plant FMU and the controller FMU in lockstep, both through their C ABI
//!   (the loop of examples/cosim_fmpy.py);
//! - the lockstep service over zenoh (loopback TCP) and over iceoryx2, each served
//!   in this process by the service library ([`service::link::ServiceLink`]).
//!
//! Every face is compared by one helper, [`assert_same_trace`], on every column
//! of trace.csv.

use std::time::Duration;

use adrc::interface::{MEASUREMENTS, OUTPUTS, OUTPUT_COUNT};
use adrc::{sample_instant, Measurement, Sample, Variant};
use fmu_import::{ControllerFmu, Fmu, Instance};
use lockstep::{run, ExperimentConfig, InProcess, Trace, TraceRow, TRACE_COLUMNS};
use plant::disturbance;
use service::client::{Iceoryx2Transport, ZenohTransport};
use service::iceoryx2_server::Iceoryx2Server;
use service::iox::Iceoryx2Options;
use service::link::{Pacing, ServiceLink};
use service::zenoh_config::ZenohOptions;
use service::zenoh_server::ZenohServer;

/// A variant of the controller on a plant with a joint-2 friction.
#[derive(Debug, Clone, Copy)]
struct Case {
    variant: Variant,
    /// Joint 2's Coulomb friction (N·m, smoothed at 0.01 rad/s as in the suite).
    coulomb2: f64,
    /// Joint 2's viscous friction (N·m·s/rad).
    viscous2: f64,
}

/// Every variant of the controller, each checked on every face. `replanning` runs
/// on two rows of the robustness suite: a Coulomb friction, on which it replans
/// after slips, and a viscous one, on which it builds its tracker in pieces.
const CASES: [Case; 4] = [
    Case {
        variant: Variant::Paper,
        coulomb2: 0.0,
        viscous2: 0.0,
    },
    Case {
        variant: Variant::Preview,
        coulomb2: 0.0,
        viscous2: 0.0,
    },
    Case {
        variant: Variant::Replanning,
        coulomb2: 0.0152,
        viscous2: 0.0,
    },
    Case {
        variant: Variant::Replanning,
        coulomb2: 0.0,
        viscous2: 0.012,
    },
];

/// The reference: the in-process run of the paper's experiment with the
/// controller's variant and the plant's joint-2 friction of `case`. For
/// `replanning` the controller has the suite's torque limit, 5.5 N·m.
fn reference(case: Case) -> (ExperimentConfig, Trace) {
    let mut config = ExperimentConfig::default();
    config.controller.variant = case.variant;
    if case.variant == Variant::Replanning {
        config.controller.torque_limit = Some(5.5);
    }
    config.plant.friction.coulomb[1] = case.coulomb2;
    config.plant.friction.viscous[1] = case.viscous2;
    if case.coulomb2 != 0.0 {
        config.plant.friction.coulomb_velocity = 0.01;
    }
    let controller = config.controller().unwrap();
    let trace = run(&config, &mut InProcess(controller)).unwrap().trace;
    assert_eq!(trace.rows.len(), 50_000);
    (config, trace)
}

/// The one comparison: every column of every row, to the bit.
fn assert_same_trace(face: &str, want: &Trace, got: &Trace) {
    assert_eq!(want.rows.len(), got.rows.len(), "{face}: number of samples");
    for (k, (a, b)) in want.rows.iter().zip(&got.rows).enumerate() {
        let (a, b) = (a.values(), b.values());
        for (column, (x, y)) in TRACE_COLUMNS.iter().zip(a.iter().zip(&b)) {
            assert!(
                x.to_bits() == y.to_bits(),
                "{face}: sample {k}, column {column}: {x:e} in process, {y:e} here"
            );
        }
    }
}

/// A cdylib of this workspace, built by cargo as a dependency of this package,
/// laid out as an unpacked FMU with its model description.
fn unpacked(md: &modeldesc::ModelDescription) -> (tempfile::TempDir, std::sync::Arc<Fmu>) {
    let exe = std::env::current_exe().unwrap();
    let deps = exe.parent().unwrap();
    let file = format!("lib{}.so", md.model_identifier);
    let so = [deps.join(&file), deps.join("..").join(&file)]
        .into_iter()
        .find(|p| p.exists())
        .unwrap_or_else(|| panic!("{file} next to the test binary"));
    let dir =
        fmu_import::unpacked_from_library(&modeldesc::xml::write(md), md.model_identifier, &so).unwrap();
    let fmu = Fmu::load(dir.path()).unwrap();
    (dir, fmu)
}

#[test]
fn in_process_is_the_documented_loop() {
    for case in CASES {
        let (config, want) = reference(case);
        let by_hand = integration_tests::lockstep_by_hand(&config);
        assert_same_trace(
            &format!("the loop of the public APIs ({case:?})"),
            &want,
            &Trace { rows: by_hand },
        );
    }
}

#[test]
fn the_controller_fmu() {
    let (_dir, fmu) = unpacked(&fmu_models::controller::description());
    for case in CASES {
        let (config, want) = reference(case);
        let parameters = fmu_models::controller::parameters(&config.controller, &config.schedule()).unwrap();
        let mut link = ControllerFmu::new(&fmu, &parameters, config.controller.sample_time).unwrap();
        let got = run(&config, &mut link).unwrap().trace;
        assert_same_trace(&format!("the controller FMU ({case:?})"), &want, &got);
    }
}

/// An instance initialised with its start values but the Integer parameters
/// `integers` and the Real parameters `reals` (by name).
fn initialised(
    fmu: &std::sync::Arc<Fmu>,
    name: &str,
    integers: &[(&str, i32)],
    reals: &[(&str, f64)],
) -> Instance {
    let mut i = fmu.instantiate(name, false).unwrap();
    for (variable, value) in integers {
        i.set_integer(&[fmu.integer_vr(variable).unwrap()], &[*value])
            .unwrap();
    }
    for (variable, value) in reals {
        i.set_real(&[fmu.real_vr(variable).unwrap()], &[*value]).unwrap();
    }
    i.setup_experiment(0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    i
}

#[test]
fn the_plant_fmu_and_the_controller_fmu() {
    for case in CASES {
        the_plant_fmu_and_the_controller_fmu_with(case);
    }
}

fn the_plant_fmu_and_the_controller_fmu_with(case: Case) {
    let (config, want) = reference(case);
    let (_c, controller_fmu) = unpacked(&fmu_models::controller::description());
    let (_p, plant_fmu) = unpacked(&fmu_models::plant::description());
    // Both at their start values (the paper's controller and plant), but the
    // controller's variant, and for `replanning` the torque limit and the plant's
    // friction.
    let index = adrc::interface::variant_index(case.variant);
    let limit = [("torque_limit", config.controller.torque_limit.unwrap_or(0.0))];
    let friction = config.plant.friction;
    let joint2 = [
        ("coulomb2", friction.coulomb[1]),
        ("coulomb_velocity", friction.coulomb_velocity),
        ("viscous2", friction.viscous[1]),
    ];
    let mut controller = initialised(&controller_fmu, "controller", &[("variant", index)], &limit);
    let mut plant = initialised(&plant_fmu, "plant", &[], &joint2);
    let vr = |fmu: &Fmu, name: &str| fmu.real_vr(name).unwrap();
    let measured = MEASUREMENTS.map(|s| vr(&controller_fmu, s.name));
    let outputs: Vec<u32> = OUTPUTS.iter().map(|s| vr(&controller_fmu, s.name)).collect();
    let state = plant::interface::OUTPUTS[..4]
        .iter()
        .map(|s| vr(&plant_fmu, s.name))
        .collect::<Vec<_>>();
    let torques = plant::interface::INPUTS.map(|s| vr(&plant_fmu, s.name));
    let ts = config.controller.sample_time;
    let mut rows = Vec::with_capacity(want.rows.len());
    for k in 0..config.steps() {
        let t = sample_instant(k, ts);
        let mut x = [0.0; 4];
        plant.get_real(&state, &mut x).unwrap();
        let m = Measurement {
            theta1: x[0],
            theta2: x[1],
        };
        controller.set_real(&measured, &m.to_array()).unwrap();
        let mut y = [0.0; OUTPUT_COUNT];
        controller.get_real(&outputs, &mut y).unwrap();
        let sample = Sample::from_array(y);
        let push = disturbance::torque_at(&config.experiment.disturbances, t);
        plant.set_real(&torques, &[sample.tau1, push]).unwrap();
        controller.do_step(t, ts).unwrap();
        plant.do_step(t, ts).unwrap();
        rows.push(TraceRow::new(t, m, &x, sample));
    }
    assert_same_trace(
        &format!("the plant FMU with the controller FMU ({case:?})"),
        &want,
        &Trace { rows },
    );
}

const TIMEOUT: Duration = Duration::from_secs(5);

#[test]
fn the_service_over_zenoh() {
    for case in CASES {
        the_service_over_zenoh_with(case);
    }
}

fn the_service_over_zenoh_with(case: Case) {
    let (config, want) = reference(case);
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let instance = "conformance".to_owned();
    let server_options = ZenohOptions {
        listen: vec![endpoint.clone()],
        ..ZenohOptions::default()
    };
    let server = ZenohServer::start(&server_options, std::slice::from_ref(&instance), TIMEOUT).unwrap();
    let client_options = ZenohOptions {
        connect: vec![endpoint],
        ..ZenohOptions::default()
    };
    let transport = ZenohTransport::connect(&client_options, &instance, TIMEOUT).unwrap();
    let mut link = ServiceLink::start(
        Box::new(transport),
        "zenoh",
        &instance,
        &config,
        Pacing::default(),
    )
    .unwrap();
    let got = run(&config, &mut link).unwrap().trace;
    drop(link);
    server.shutdown().unwrap();
    assert_same_trace(&format!("the service over zenoh ({case:?})"), &want, &got);
}

#[test]
fn the_service_over_iceoryx2() {
    for case in CASES {
        the_service_over_iceoryx2_with(case);
    }
}

fn the_service_over_iceoryx2_with(case: Case) {
    let (config, want) = reference(case);
    let options = Iceoryx2Options {
        prefix: Some(format!("adrcconf{}_", std::process::id())),
        busy_poll: false,
    };
    let instance = "conformance".to_owned();
    let server = Iceoryx2Server::start(&options, std::slice::from_ref(&instance), TIMEOUT).unwrap();
    let transport = Iceoryx2Transport::connect(&options, &instance, TIMEOUT).unwrap();
    let mut link = ServiceLink::start(
        Box::new(transport),
        "iceoryx2",
        &instance,
        &config,
        Pacing::default(),
    )
    .unwrap();
    let got = run(&config, &mut link).unwrap().trace;
    drop(link);
    server.shutdown().unwrap();
    assert_same_trace(&format!("the service over iceoryx2 ({case:?})"), &want, &got);
}
