//! Rest-to-rest reference schedules.

use adrc::{PhysicalParams, Schedule, Segment};
use approx::assert_relative_eq;
use std::f64::consts::PI;

#[test]
fn paper_schedule() {
    let b = PhysicalParams::default().betas();
    let s = Schedule::paper(&b);
    let f = (b.b2 + b.b3) / b.b2 * (PI / 5.0) - PI / 5.0;
    assert_relative_eq!(f, b.b3 / b.b2 * PI / 5.0, max_relative = 1e-14);
    let value = |t: f64| s.evaluate(t).value();
    assert_eq!(value(0.0), 0.0);
    assert_eq!(value(3.5), 0.0);
    assert_eq!(value(5.5), f);
    assert_eq!(value(8.0), f);
    assert_eq!(value(12.5), -f);
    assert_eq!(value(15.0), -f);
    assert_eq!(value(20.0), 0.0);
    assert_eq!(value(49.999), 0.0);
    assert_relative_eq!(value(4.5), f / 2.0, max_relative = 1e-14);
    assert_relative_eq!(value(11.5), 0.0, epsilon = 1e-15);
}

#[test]
fn derivatives_vanish_at_both_ends_and_match_finite_differences() {
    let s = Schedule {
        initial: 0.3,
        segments: vec![Segment {
            start: 1.0,
            end: 3.0,
            target: -0.7,
        }],
    };
    for t in [1.0, 3.0 - 1e-12] {
        let d = s.evaluate(t).derivatives;
        for (k, v) in d.iter().enumerate().skip(1) {
            assert!(v.abs() < 1e-9, "derivative {k} at {t} is {v}");
        }
    }
    // Central differences of each derivative give the next one.
    let h = 1e-5;
    for t in [1.3, 1.9, 2.0, 2.71] {
        let (lo, mid, hi) = (s.evaluate(t - h), s.evaluate(t), s.evaluate(t + h));
        for k in 0..4 {
            let fd = (hi.derivatives[k] - lo.derivatives[k]) / (2.0 * h);
            assert_relative_eq!(fd, mid.derivatives[k + 1], epsilon = 1e-5, max_relative = 1e-5);
        }
    }
    // A monotone move between the two rests.
    let mut last = s.evaluate(1.0).value();
    for i in 1..=200 {
        let v = s.evaluate(1.0 + 2.0 * i as f64 / 200.0).value();
        assert!(v <= last + 1e-15);
        last = v;
    }
    assert_eq!(s.evaluate(5.0).value(), -0.7);
}

#[test]
fn invalid_schedules_name_the_key() {
    let seg = |start, end| Segment {
        start,
        end,
        target: 1.0,
    };
    let cases = [
        (vec![seg(2.0, 1.0)], "trajectory.segments[0].end"),
        (vec![seg(0.0, 2.0), seg(1.0, 3.0)], "trajectory.segments[1].start"),
        (vec![seg(0.0, f64::NAN)], "trajectory.segments[0].end"),
    ];
    for (segments, key) in cases {
        let s = Schedule {
            initial: 0.0,
            segments,
        };
        assert_eq!(s.validate("trajectory").unwrap_err().key, key);
    }
}
