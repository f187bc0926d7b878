//! The two packaged FMUs, `PendubotADRC.fmu` and `PendubotPlant.fmu`, in lockstep
//! through the [`fmi`] crate (crates.io), an importer written independently of this
//! repository's `fmu-import`: the loop of `examples/cosim_fmpy.py`, the same calls in
//! the same order and the same pushes on link 2, writing the same `trace.csv` (every
//! float as Python's `repr` prints it), so that a test can compare the two files byte
//! for byte.
//!
//! ```sh
//! cargo run --release -p fmi-crate-importer --features importer -- --out out/fmi-crate
//! ```
//!
//! Options: `--controller PATH`, `--plant PATH` (default: `target/fmu/*.fmu`, or under
//! `$CARGO_TARGET_DIR`), `--out DIR` (default `out/fmi-crate`), `--duration SECONDS`
//! (default 50).

use std::collections::HashMap;
use std::error::Error;
use std::fs;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::traits::FmiImport;
use fmi_crate_importer::{push, TS};

type Result<T> = std::result::Result<T, Box<dyn Error>>;

/// An instantiated and initialised FMU, and its value references by name.
struct Fmu {
    instance: InstanceCS,
    vr: HashMap<String, u32>,
    // Declared last: the unpacked FMU outlives its instance (fields drop in order).
    _import: Fmi2Import,
}

impl Fmu {
    /// Unpacks, instantiates and initialises the FMU at `path`, as `start()` of
    /// cosim_fmpy.py: fmi2Instantiate (not visible, no logging), fmi2SetupExperiment
    /// (start 0, no tolerance, no stop time), fmi2EnterInitializationMode,
    /// fmi2ExitInitializationMode.
    fn start(path: &Path, name: &str) -> Result<Fmu> {
        let import: Fmi2Import = fmi::import::from_path(path)?;
        let vr = import
            .model_description()
            .model_variables
            .variables
            .iter()
            .map(|v| (v.name.clone(), v.value_reference))
            .collect();
        let mut instance = import.instantiate_cs(name, false, false)?;
        instance.setup_experiment(None, 0.0, None)?;
        Common::enter_initialization_mode(&mut instance)?;
        Common::exit_initialization_mode(&mut instance)?;
        Ok(Fmu {
            instance,
            vr,
            _import: import,
        })
    }

    /// The value references of `names`.
    fn refs(&self, names: &[&str]) -> Result<Vec<u32>> {
        names
            .iter()
            .map(|n| {
                self.vr
                    .get(*n)
                    .copied()
                    .ok_or_else(|| format!("no variable {n}").into())
            })
            .collect()
    }

    fn get(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        self.instance.get_real(vrs, values)?;
        Ok(())
    }

    fn set(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        self.instance.set_real(vrs, values)?;
        Ok(())
    }

    fn step(&mut self, t: f64, h: f64) -> Result<()> {
        self.instance.do_step(t, h, true)?;
        Ok(())
    }

    /// fmi2Terminate; fmi2FreeInstance follows when the instance is dropped.
    fn finish(mut self) -> Result<()> {
        Common::terminate(&mut self.instance)?;
        Ok(())
    }
}

struct Args {
    controller: PathBuf,
    plant: PathBuf,
    out: PathBuf,
    duration: f64,
}

fn parse_args() -> Result<Args> {
    let fmus =
        PathBuf::from(std::env::var_os("CARGO_TARGET_DIR").unwrap_or_else(|| "target".into())).join("fmu");
    let mut args = Args {
        controller: fmus.join("PendubotADRC.fmu"),
        plant: fmus.join("PendubotPlant.fmu"),
        out: PathBuf::from("out/fmi-crate"),
        duration: 50.0,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--controller" => args.controller = value()?.into(),
            "--plant" => args.plant = value()?.into(),
            "--out" => args.out = value()?.into(),
            "--duration" => args.duration = value()?.parse()?,
            "-h" | "--help" => {
                println!(
                    "fmi-crate-importer [--controller PATH] [--plant PATH] [--out DIR] [--duration SECONDS]"
                );
                std::process::exit(0);
            }
            other => return Err(format!("unknown argument {other:?}").into()),
        }
    }
    Ok(args)
}

fn run(args: &Args) -> Result<Vec<[f64; 10]>> {
    let mut controller = Fmu::start(&args.controller, "controller")?;
    let mut plant = Fmu::start(&args.plant, "plant")?;
    let plant_out = plant.refs(&["theta1", "theta2", "omega1", "omega2"])?;
    let plant_in = plant.refs(&["tau1", "tau2_disturbance"])?;
    let controller_in = controller.refs(&["theta1", "theta2"])?;
    let controller_out = controller.refs(&[
        "tau1",
        "flat_output",
        "flat_reference",
        "tracking_error",
        "disturbance_estimate",
    ])?;

    // round(duration / TS) samples, as Python's round (ties to even).
    let steps = (args.duration / TS).round_ties_even() as usize;
    let mut rows = Vec::with_capacity(steps);
    let (mut y, mut u) = ([0.0; 4], [0.0; 5]);
    for k in 0..steps {
        let t = k as f64 * TS;
        plant.get(&plant_out, &mut y)?; // the plant at t_k
        controller.set(&controller_in, &y[..2])?;
        controller.get(&controller_out, &mut u)?; // tau_k
        plant.set(&plant_in, &[u[0], push(t)])?;
        controller.step(t, TS)?; // observers advance with tau_k
        plant.step(t, TS)?; // model (1) over [t_k, t_k+1)
        rows.push([t, y[0], y[1], y[2], y[3], u[0], u[1], u[2], u[3], u[4]]);
    }
    controller.finish()?;
    plant.finish()?;
    Ok(rows)
}

fn write_trace(path: &Path, rows: &[[f64; 10]]) -> Result<()> {
    let mut f = BufWriter::new(fs::File::create(path)?);
    fmi_crate_importer::write_trace(&mut f, rows)?;
    Ok(())
}

fn main() -> Result<()> {
    let args = parse_args()?;
    let rows = run(&args)?;
    fs::create_dir_all(&args.out)?;
    let trace = args.out.join("trace.csv");
    write_trace(&trace, &rows)?;
    println!("{} rows -> {}", rows.len(), trace.display());
    Ok(())
}
