//! What the `fmi-crate-importer` program shares with `examples/cosim_fmpy.py`, apart
//! from FMI: the sample period, the pushes on link 2, and `trace.csv` with every float
//! as Python's `repr` writes it. The program itself (`src/main.rs`, feature
//! `importer`) drives the FMUs through the `fmi` crate.

use std::io::{self, Write};

/// The controller's sample period (s).
pub const TS: f64 = 0.001;
/// The pushes on joint 2: (start s, length s, torque N·m), as in `cosim_fmpy.py`
/// and `plant::disturbance::paper_pulses`.
pub const PUSHES: [(f64, f64, f64); 2] = [(22.0, 0.2, 0.05), (30.0, 0.2, -0.05)];
/// The columns of trace.csv.
pub const COLUMNS: [&str; 11] = [
    "t",
    "theta1",
    "theta2",
    "omega1",
    "omega2",
    "tau1",
    "flat_output",
    "flat_reference",
    "tracking_error",
    "disturbance_estimate",
    "applied",
];

/// The disturbance torque on joint 2 at `t`: the pushes active at `t`, summed from
/// −0.0 as `f64`'s `Sum` (the plant crate's `torque_at`) and cosim_fmpy.py do.
pub fn push(t: f64) -> f64 {
    PUSHES
        .iter()
        .filter(|&&(begin, length, _)| begin <= t && t < begin + length)
        .fold(-0.0, |sum, &(_, _, torque)| sum + torque)
}

/// `x` as Python's `repr(float)` writes it: the shortest digits that read back to
/// the same bits, in positional notation for decimal exponents −4 to 15 (always
/// with a fractional part), otherwise as `d.ddde±XX`.
pub fn py_repr(x: f64) -> String {
    if x.is_nan() {
        return "nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf" } else { "-inf" }.into();
    }
    // Rust's `{:e}` prints the same shortest round-trip digits: "-1.2345e-5".
    let sci = format!("{x:e}");
    let (mantissa, exponent) = sci.split_once('e').expect("`{:e}` has an exponent");
    let exponent: i32 = exponent.parse().expect("`{:e}` has an integer exponent");
    let (sign, mantissa) = match mantissa.strip_prefix('-') {
        Some(m) => ("-", m),
        None => ("", mantissa),
    };
    let digits: String = mantissa.chars().filter(|c| *c != '.').collect();
    let body = if !(-4..16).contains(&exponent) {
        let (first, rest) = digits.split_at(1);
        let dot = if rest.is_empty() {
            String::new()
        } else {
            format!(".{rest}")
        };
        let esign = if exponent < 0 { '-' } else { '+' };
        format!("{first}{dot}e{esign}{:02}", exponent.abs())
    } else if exponent >= 0 {
        let point = exponent as usize + 1;
        if digits.len() > point {
            format!("{}.{}", &digits[..point], &digits[point..])
        } else {
            format!("{digits}{}.0", "0".repeat(point - digits.len()))
        }
    } else {
        format!("0.{}{digits}", "0".repeat((-exponent - 1) as usize))
    };
    format!("{sign}{body}")
}

/// Writes trace.csv: the header [`COLUMNS`], then one line per row, each float as
/// [`py_repr`] writes it, then `applied` = 1 (the format of cosim_fmpy.py).
pub fn write_trace(out: &mut impl Write, rows: &[[f64; 10]]) -> io::Result<()> {
    writeln!(out, "{}", COLUMNS.join(","))?;
    for row in rows {
        let fields: Vec<String> = row.iter().map(|v| py_repr(*v)).collect();
        writeln!(out, "{},1", fields.join(","))?;
    }
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::{push, py_repr, write_trace};

    #[test]
    fn floats_are_written_as_python_repr_writes_them() {
        for (x, python) in [
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (1.0, "1.0"),
            (0.001, "0.001"),
            (0.0001, "0.0001"),
            (0.00001, "1e-05"),
            (std::f64::consts::FRAC_PI_2, "1.5707963267948966"),
            (-7.134971495893435e-11, "-7.134971495893435e-11"),
            (1234.5, "1234.5"),
            (1e15, "1000000000000000.0"),
            (1e16, "1e+16"),
            (1.25e16, "1.25e+16"),
            (6.496978747532966e-20, "6.496978747532966e-20"),
            (1e-100, "1e-100"),
            (f64::MAX, "1.7976931348623157e+308"),
            (5e-324, "5e-324"),
            (49.999, "49.999"),
        ] {
            assert_eq!(py_repr(x), python, "{x:e}");
        }
    }

    #[test]
    fn the_pushes_are_the_pulses_of_cosim_fmpy() {
        assert_eq!(push(0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!(push(21.999), -0.0);
        assert_eq!(push(22.0), 0.05);
        assert_eq!(push(22.199), 0.05);
        assert_eq!(push(30.1), -0.05);
        assert_eq!(push(30.2).to_bits(), (-0.0f64).to_bits());
    }

    #[test]
    fn the_trace_has_the_header_and_one_line_per_row() {
        let mut out = Vec::new();
        let row = [0.001, 1.5, -0.0, 0.0, 1e-05, 2.0, 3.0, 4.0, 5.0, 6.0];
        write_trace(&mut out, &[row]).unwrap();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "t,theta1,theta2,omega1,omega2,tau1,flat_output,flat_reference,tracking_error,\
             disturbance_estimate,applied\n0.001,1.5,-0.0,0.0,1e-05,2.0,3.0,4.0,5.0,6.0,1\n"
        );
    }
}
