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

use anyhow::{anyhow, Context, Result};
use clap::Parser;
use fmu_import::{Fmu, Instance};

/// Replays the measurements of a trace.csv into a controller FMU and writes the
/// bits of the torques it returns (see the example's docs).
#[derive(Debug, Parser)]
#[command(group(clap::ArgGroup::new("crossing").args(["save_state_at", "resume_at"]).requires("state")))]
struct Args {
    /// The controller FMU: a .fmu, an unpacked FMU, or its binaries/<platform> library.
    #[arg(long)]
    fmu: PathBuf,
    /// A `pendubot run` trace.csv: its columns theta1, theta2 are fed at each sample.
    #[arg(long)]
    measurements: PathBuf,
    /// Where the torques go: one line per sample, `k` and τ1's 16 hexadecimal digits.
    #[arg(long)]
    out: PathBuf,
    /// Serialize the FMU state into --state after sample K − 1, and run on.
    #[arg(long, value_name = "K")]
    save_state_at: Option<usize>,
    /// Start from the FMU state in --state at sample K.
    #[arg(long, value_name = "K")]
    resume_at: Option<usize>,
    /// The file of the serialized FMU state.
    #[arg(long, value_name = "FILE", requires = "crossing")]
    state: Option<PathBuf>,
}

/// θ1, θ2 of each row of a trace.csv.
fn read_measurements(path: &PathBuf) -> Result<Vec<[f64; 2]>> {
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|c| *c == name)
            .ok_or_else(|| anyhow!("{}: no column {name}", path.display()))
    };
    let (i1, i2) = (column("theta1")?, column("theta2")?);
    lines
        .enumerate()
        .map(|(row, line)| {
            let fields: Vec<&str> = line.split(',').collect();
            let read = |i: usize| -> Result<f64> {
                fields
                    .get(i)
                    .and_then(|f| f.parse().ok())
                    .ok_or_else(|| anyhow!("{}: row {}: not a number in column {i}", path.display(), row + 2))
            };
            Ok([read(i1)?, read(i2)?])
        })
        .collect()
}

/// An FMI call's error, with the function's name.
fn fmi(what: &str) -> impl FnOnce(fmu_import::CallError) -> anyhow::Error + '_ {
    move |e| anyhow!("{what}: {e}")
}

fn main() -> Result<()> {
    let args = Args::parse();
    let measurements = read_measurements(&args.measurements)?;
    let fmu = Fmu::load(&args.fmu).with_context(|| args.fmu.display().to_string())?;
    let h = fmu
        .description()
        .default_experiment
        .map(|(_, _, step)| step)
        .context("the FMU has no DefaultExperiment step size")?;
    let vr = |name: &str| {
        fmu.real_vr(name)
            .ok_or_else(|| anyhow!("the FMU has no Real {name}"))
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
        let bytes = std::fs::read(path).with_context(|| path.display().to_string())?;
        let state = c
            .deserialize_state(&bytes)
            .map_err(fmi("fmi2DeSerializeFMUstate"))?;
        c.set_state(&state).map_err(fmi("fmi2SetFMUstate"))?;
        c.free_state(state).map_err(fmi("fmi2FreeFMUstate"))?;
    }

    let file = std::fs::File::create(&args.out).with_context(|| args.out.display().to_string())?;
    let mut out = BufWriter::new(file);
    for (k, [t1, t2]) in measurements.iter().enumerate().skip(first) {
        if args.save_state_at == Some(k) {
            let path = args.state.as_ref().expect("checked with --save-state-at");
            let state = c.get_state().map_err(fmi("fmi2GetFMUstate"))?;
            let bytes = c.serialize_state(&state).map_err(fmi("fmi2SerializeFMUstate"))?;
            c.free_state(state).map_err(fmi("fmi2FreeFMUstate"))?;
            std::fs::write(path, bytes).with_context(|| path.display().to_string())?;
        }
        c.set_real(&[theta1, theta2], &[*t1, *t2])
            .map_err(fmi("fmi2SetReal"))?;
        let mut tau = [0.0];
        c.get_real(&[tau1], &mut tau).map_err(fmi("fmi2GetReal"))?;
        writeln!(out, "{k} {:016x}", tau[0].to_bits())?;
        c.do_step(k as f64 * h, h).map_err(fmi("fmi2DoStep"))?;
    }
    out.flush()?;
    c.terminate().map_err(fmi("fmi2Terminate"))?;
    Ok(())
}
