//! Replays recorded measurements into a controller FMU and writes the torques it
//! returns, bit for bit: the check that one FMU's binaries for two platforms
//! (`binaries/linux64` and `binaries/win64`) compute the same controller. Built for
//! each platform, and for Windows run under Wine (scripts/test.sh).
//!
//! ```sh
//! cargo run --release -p fmu-import --example replay -- \
//!     --fmu target/fmu/PendubotADRC.fmu --measurements out/paper/trace.csv --out torques.txt
//! ```
//!
//! At each sample k of the measurements (the columns `theta1`, `theta2` of a
//! `pendubot run` trace.csv): fmi2SetReal θ1, θ2; fmi2GetReal τ1; fmi2DoStep from
//! t_k = k·h, with h the FMU's DefaultExperiment step size. `--out` gets one line
//! per sample, `k` and the 16 hexadecimal digits of τ1's bits.
//!
//! FMU states across platforms: `--save-state-at K --state FILE` serializes the
//! FMU state (fmi2GetFMUstate, fmi2SerializeFMUstate) after sample K − 1 into FILE
//! and runs on; `--resume-at K --state FILE` starts instead from such a state
//! (fmi2DeSerializeFMUstate, fmi2SetFMUstate) at sample K, and writes the torques
//! from there. A state the FMU refuses ends the program with the FMU's logged
//! reason (exit status 1).

use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use fmu_import::{Fmu, Instance};

/// The command line (see the module docs).
#[derive(Debug, Default)]
struct Args {
    fmu: PathBuf,
    measurements: PathBuf,
    out: PathBuf,
    save_state_at: Option<usize>,
    resume_at: Option<usize>,
    state: Option<PathBuf>,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args::default();
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        let sample = |v: String| v.parse().map_err(|e| format!("{flag} {v}: {e}"));
        match flag.as_str() {
            "--fmu" => args.fmu = value()?.into(),
            "--measurements" => args.measurements = value()?.into(),
            "--out" => args.out = value()?.into(),
            "--save-state-at" => args.save_state_at = Some(sample(value()?)?),
            "--resume-at" => args.resume_at = Some(sample(value()?)?),
            "--state" => args.state = Some(value()?.into()),
            other => return Err(format!("unknown argument {other} (see the example's docs)")),
        }
    }
    for (name, path) in [
        ("--fmu", &args.fmu),
        ("--measurements", &args.measurements),
        ("--out", &args.out),
    ] {
        if path.as_os_str().is_empty() {
            return Err(format!("{name} is required"));
        }
    }
    let state_flags = usize::from(args.save_state_at.is_some()) + usize::from(args.resume_at.is_some());
    if state_flags > 1 || (state_flags == 1) != args.state.is_some() {
        return Err("--state goes with one of --save-state-at and --resume-at".into());
    }
    Ok(args)
}

/// θ1, θ2 of each row of a trace.csv.
fn read_measurements(path: &PathBuf) -> Result<Vec<[f64; 2]>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|c| *c == name)
            .ok_or_else(|| format!("{}: no column {name}", path.display()))
    };
    let (i1, i2) = (column("theta1")?, column("theta2")?);
    lines
        .enumerate()
        .map(|(row, line)| {
            let fields: Vec<&str> = line.split(',').collect();
            let read = |i: usize| -> Result<f64, String> {
                fields
                    .get(i)
                    .and_then(|f| f.parse().ok())
                    .ok_or_else(|| format!("{}: row {}: not a number in column {i}", path.display(), row + 2))
            };
            Ok([read(i1)?, read(i2)?])
        })
        .collect()
}

fn fmi(what: &str) -> impl FnOnce(fmu_import::CallError) -> String + '_ {
    move |e| format!("{what}: {e}")
}

fn run(args: &Args) -> Result<(), String> {
    let measurements = read_measurements(&args.measurements)?;
    let fmu = Fmu::load(&args.fmu).map_err(|e| format!("{}: {e}", args.fmu.display()))?;
    let h = fmu
        .description()
        .default_experiment
        .map(|(_, _, step)| step)
        .ok_or("the FMU has no DefaultExperiment step size")?;
    let vr = |name: &str| {
        fmu.real_vr(name)
            .ok_or_else(|| format!("the FMU has no Real {name}"))
    };
    let (theta1, theta2, tau1) = (vr("theta1")?, vr("theta2")?, vr("tau1")?);

    let mut c: Instance = fmu.instantiate("replay", false).map_err(fmi("fmi2Instantiate"))?;
    c.setup_experiment(0.0, None)
        .map_err(fmi("fmi2SetupExperiment"))?;
    c.enter_initialization_mode()
        .map_err(fmi("fmi2EnterInitializationMode"))?;
    c.exit_initialization_mode()
        .map_err(fmi("fmi2ExitInitializationMode"))?;

    let first = args.resume_at.unwrap_or(0);
    if let (Some(_), Some(path)) = (args.resume_at, &args.state) {
        let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let state = c
            .deserialize_state(&bytes)
            .map_err(fmi("fmi2DeSerializeFMUstate"))?;
        c.set_state(&state).map_err(fmi("fmi2SetFMUstate"))?;
        c.free_state(state).map_err(fmi("fmi2FreeFMUstate"))?;
    }

    let file = std::fs::File::create(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let mut out = BufWriter::new(file);
    for (k, [t1, t2]) in measurements.iter().enumerate().skip(first) {
        if args.save_state_at == Some(k) {
            let path = args.state.as_ref().expect("checked with --save-state-at");
            let state = c.get_state().map_err(fmi("fmi2GetFMUstate"))?;
            let bytes = c.serialize_state(&state).map_err(fmi("fmi2SerializeFMUstate"))?;
            c.free_state(state).map_err(fmi("fmi2FreeFMUstate"))?;
            std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))?;
        }
        c.set_real(&[theta1, theta2], &[*t1, *t2])
            .map_err(fmi("fmi2SetReal"))?;
        let mut tau = [0.0];
        c.get_real(&[tau1], &mut tau).map_err(fmi("fmi2GetReal"))?;
        writeln!(out, "{k} {:016x}", tau[0].to_bits()).map_err(|e| e.to_string())?;
        c.do_step(k as f64 * h, h).map_err(fmi("fmi2DoStep"))?;
    }
    out.flush().map_err(|e| e.to_string())?;
    c.terminate().map_err(fmi("fmi2Terminate"))?;
    Ok(())
}

fn main() -> ExitCode {
    match parse_args().and_then(|args| run(&args)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("replay: {e}");
            ExitCode::FAILURE
        }
    }
}
