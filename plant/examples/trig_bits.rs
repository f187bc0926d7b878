//! The bits of the sines and cosines the plant's model (1) takes of a trace's angles,
//! as the standard library computes them on the platform it is built for: the probe
//! that traces a difference between two platforms' closed loops to the C library
//! (Rust's `f64::sin_cos` and `f64::cos` call the platform's `sin` and `cos`: glibc's
//! libm on linux64, msvcrt.dll's on win64). tests/python/test_win64.py runs it on both.
//!
//! ```sh
//! cargo run --release -p plant --example trig_bits -- out/paper/trace.csv > trig.txt
//! ```
//!
//! One line per row of the trace.csv (its columns `theta1`, `theta2`): the 16
//! hexadecimal digits of the bits of sin θ2, cos θ2, cos θ1 and cos(θ1 + θ2), the
//! four values `adrc::model::Pendubot::derivative` takes (with
//! `Trigonometry::Exact`, the plant's).

use std::io::{BufWriter, Write};
use std::process::ExitCode;

fn run(path: &str) -> Result<(), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|c| *c == name)
            .ok_or_else(|| format!("{path}: no column {name}"))
    };
    let (i1, i2) = (column("theta1")?, column("theta2")?);
    let mut out = BufWriter::new(std::io::stdout().lock());
    for (row, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        let angle = |i: usize| -> Result<f64, String> {
            let field = fields
                .get(i)
                .ok_or_else(|| format!("{path}: row {row} is short"))?;
            field
                .parse()
                .map_err(|e| format!("{path}: row {row}: {field:?}: {e}"))
        };
        let (t1, t2) = (angle(i1)?, angle(i2)?);
        let (s2, c2) = t2.sin_cos();
        let values = [s2, c2, t1.cos(), (t1 + t2).cos()];
        let line: Vec<String> = values.iter().map(|v| format!("{:016x}", v.to_bits())).collect();
        writeln!(out, "{}", line.join(" ")).map_err(|e| e.to_string())?;
    }
    out.flush().map_err(|e| e.to_string())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [path] = args.as_slice() else {
        eprintln!("usage: trig_bits TRACE.csv");
        return ExitCode::from(2);
    };
    match run(path) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("trig_bits: {e}");
            ExitCode::FAILURE
        }
    }
}
