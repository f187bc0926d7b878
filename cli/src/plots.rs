//! The PNG plots of `pendubot run`, laid out like the paper's Figures 5–7.

use std::path::Path;

use plotters::prelude::*;

use lockstep::{Trace, TraceRow};

/// One line of a panel.
struct Series {
    label: &'static str,
    color: RGBColor,
    value: fn(&TraceRow) -> f64,
}

/// One panel: a y axis label and its lines against t.
struct Panel {
    y_label: &'static str,
    series: Vec<Series>,
}

const BLUE: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(255, 127, 14);
const GREEN: RGBColor = RGBColor(44, 160, 44);
const RED: RGBColor = RGBColor(214, 39, 40);

/// The figures, by file name.
fn figures() -> Vec<(&'static str, &'static str, Vec<Panel>)> {
    vec![
        (
            "flat_output.png",
            "Flat output f_δ and its reference f* (Fig. 5)",
            vec![
                Panel {
                    y_label: "flat output [rad]",
                    series: vec![
                        Series {
                            label: "f* (reference)",
                            color: ORANGE,
                            value: |r| r.sample.flat_reference,
                        },
                        Series {
                            label: "f_δ",
                            color: BLUE,
                            value: |r| r.sample.flat_output,
                        },
                    ],
                },
                Panel {
                    y_label: "e_f0 = f_δ − f* [rad]",
                    series: vec![Series {
                        label: "tracking error",
                        color: RED,
                        value: |r| r.sample.tracking_error,
                    }],
                },
            ],
        ),
        (
            "angles.png",
            "Link angles (Fig. 6)",
            vec![
                Panel {
                    y_label: "θ1 [rad]",
                    series: vec![Series {
                        label: "θ1",
                        color: BLUE,
                        value: |r| r.measured.theta1,
                    }],
                },
                Panel {
                    y_label: "θ2 [rad]",
                    series: vec![Series {
                        label: "θ2",
                        color: GREEN,
                        value: |r| r.measured.theta2,
                    }],
                },
            ],
        ),
        (
            "torque.png",
            "Control torque and the disturbance estimate ẑ1 (Fig. 7)",
            vec![
                Panel {
                    y_label: "τ1 [N·m]",
                    series: vec![Series {
                        label: "τ1",
                        color: BLUE,
                        value: |r| r.sample.tau1,
                    }],
                },
                Panel {
                    y_label: "ẑ1 [rad/s⁴]",
                    series: vec![Series {
                        label: "ẑ1 (total disturbance estimate)",
                        color: RED,
                        value: |r| r.sample.disturbance_estimate,
                    }],
                },
            ],
        ),
    ]
}

/// The file names of the plots [`draw_all`] writes.
pub fn file_names() -> Vec<&'static str> {
    figures().into_iter().map(|(name, _, _)| name).collect()
}

/// Draws every figure into `dir`.
pub fn draw_all(dir: &Path, trace: &Trace) -> Result<(), Box<dyn std::error::Error>> {
    for (name, title, panels) in figures() {
        draw(&dir.join(name), title, &panels, trace)?;
    }
    Ok(())
}

fn draw(path: &Path, title: &str, panels: &[Panel], trace: &Trace) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::new(path, (1200, 380 * panels.len() as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 26))?;
    let t_end = trace.rows.last().map_or(1.0, |r| r.t);
    for (area, panel) in root.split_evenly((panels.len(), 1)).iter().zip(panels) {
        let (lo, hi) = y_range(trace, panel);
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..t_end, lo..hi)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_desc("t [s]")
            .y_desc(panel.y_label)
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .draw()?;
        for s in &panel.series {
            let color = s.color;
            chart
                .draw_series(LineSeries::new(
                    trace.rows.iter().map(|r| (r.t, (s.value)(r))),
                    color.stroke_width(2),
                ))?
                .label(s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// The y range of a panel with a 5 % margin (and a minimum height).
fn y_range(trace: &Trace, panel: &Panel) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for r in &trace.rows {
        for s in &panel.series {
            let v = (s.value)(r);
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}
