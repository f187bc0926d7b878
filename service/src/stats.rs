//! Round-trip statistics: p50, p99, p99.9 and max of the recorded durations.

use std::fmt;
use std::time::Duration;

/// Recorded round-trip times.
#[derive(Debug, Clone, Default)]
pub struct RoundTrips {
    nanos: Vec<u64>,
}

/// The summary of [`RoundTrips`] (µs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RoundTripSummary {
    /// Number of round trips.
    pub count: usize,
    /// Median (µs).
    pub p50_us: f64,
    /// 99th percentile (µs).
    pub p99_us: f64,
    /// 99.9th percentile (µs).
    pub p999_us: f64,
    /// Largest (µs).
    pub max_us: f64,
    /// Mean (µs).
    pub mean_us: f64,
}

impl RoundTrips {
    /// Room for `n` round trips.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            nanos: Vec::with_capacity(n),
        }
    }

    /// Records one round trip.
    pub fn record(&mut self, d: Duration) {
        self.nanos.push(d.as_nanos().min(u64::MAX as u128) as u64);
    }

    /// Number recorded.
    pub fn len(&self) -> usize {
        self.nanos.len()
    }

    /// Whether none is recorded.
    pub fn is_empty(&self) -> bool {
        self.nanos.is_empty()
    }

    /// The summary (all zero when empty). Percentiles are nearest-rank.
    pub fn summary(&self) -> RoundTripSummary {
        let mut v = self.nanos.clone();
        v.sort_unstable();
        let n = v.len();
        let rank = |p: f64| -> f64 {
            if n == 0 {
                return 0.0;
            }
            // The 1e-9 keeps p × n that is an integer from rounding up.
            let i = ((p / 100.0) * n as f64 - 1e-9).ceil() as usize;
            v[i.clamp(1, n) - 1] as f64 / 1e3
        };
        let mean = if n == 0 {
            0.0
        } else {
            v.iter().map(|&x| x as f64).sum::<f64>() / n as f64 / 1e3
        };
        RoundTripSummary {
            count: n,
            p50_us: rank(50.0),
            p99_us: rank(99.0),
            p999_us: rank(99.9),
            max_us: v.last().map_or(0.0, |&x| x as f64 / 1e3),
            mean_us: mean,
        }
    }
}

impl fmt::Display for RoundTripSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "round trips: {} | p50 {:.1} us | p99 {:.1} us | p99.9 {:.1} us | max {:.1} us",
            self.count, self.p50_us, self.p99_us, self.p999_us, self.max_us
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let mut r = RoundTrips::default();
        for i in 1..=1000u64 {
            r.record(Duration::from_micros(i));
        }
        let s = r.summary();
        assert_eq!(s.count, 1000);
        assert_eq!(s.p50_us, 500.0);
        assert_eq!(s.p99_us, 990.0);
        assert_eq!(s.p999_us, 999.0);
        assert_eq!(s.max_us, 1000.0);
        assert_eq!(RoundTrips::default().summary().p99_us, 0.0);
    }
}
