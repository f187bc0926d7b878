//! A session of the service as the plant's `lockstep::ControllerLink`: what
//! `pendubot run --controller zenoh|iceoryx2` drives, optionally paced at the
//! sample rate of wall time (`--realtime`).

use std::time::{Duration, Instant};

use adrc::{Measurement, Sample};
use lockstep::{ControllerLink, ExperimentConfig, LinkError};

use crate::client::{ClientError, ServiceClient, Transport};
use crate::reset::ResetParameters;

/// How the link paces the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Pacing {
    /// Pace the plant at the sample rate of wall time and count deadline misses.
    pub realtime: bool,
    /// Spin instead of sleeping while waiting for the next slot.
    pub busy_poll: bool,
}

/// A service client as the plant's controller link.
pub struct ServiceLink {
    client: ServiceClient,
    transport: &'static str,
    pacing: Pacing,
    sample_time: f64,
    start: Option<Instant>,
    deadline_misses: u64,
    steps: u64,
}

impl ServiceLink {
    /// Starts a session with the experiment's controller and schedule on
    /// `transport` (named `name` in the report), connected to `instance`.
    pub fn start(
        transport: Box<dyn Transport + Send>,
        name: &'static str,
        instance: &str,
        config: &ExperimentConfig,
        pacing: Pacing,
    ) -> Result<Self, ClientError> {
        let mut client = ServiceClient::new(transport);
        let params = ResetParameters {
            version: None,
            controller: Some(config.controller.clone()),
            trajectory: config.trajectory.clone(),
        };
        client.reset(&params).map_err(|e| match e {
            ClientError::Refused { what, code, message } => ClientError::Refused {
                what: format!("{what} of instance {instance}"),
                code,
                message,
            },
            other => other,
        })?;
        Ok(Self {
            client,
            transport: name,
            pacing,
            sample_time: config.controller.sample_time,
            start: None,
            deadline_misses: 0,
            steps: 0,
        })
    }

    /// Waits until sample `k`'s slot begins (spinning all the way with
    /// `busy_poll`).
    fn pace(&mut self, k: u64) -> Instant {
        let start = *self.start.get_or_insert_with(Instant::now);
        let slot = start + Duration::from_secs_f64(adrc::sample_instant(k, self.sample_time));
        crate::pacing::wait_until(slot, self.pacing.busy_poll);
        slot
    }
}

impl ControllerLink for ServiceLink {
    fn exchange(&mut self, k: u64, t: f64, m: Measurement) -> Result<Sample, LinkError> {
        let slot = self.pacing.realtime.then(|| self.pace(k));
        let r = self.client.step(k, t, m.theta1, m.theta2)?;
        if let Some(slot) = slot {
            // The reply must come within the sample period that began at the slot.
            if Instant::now() > slot + Duration::from_secs_f64(self.sample_time) {
                self.deadline_misses += 1;
            }
        }
        self.steps += 1;
        Ok(r.sample())
    }

    fn report(&self) -> Vec<(String, String)> {
        let s = self.client.round_trips().summary();
        let mut rows = vec![
            (format!("{} round trips", self.transport), s.count.to_string()),
            (
                "round trip p50 / p99".to_owned(),
                format!("{:.1} us / {:.1} us", s.p50_us, s.p99_us),
            ),
            (
                "round trip p99.9 / max".to_owned(),
                format!("{:.1} us / {:.1} us", s.p999_us, s.max_us),
            ),
        ];
        if self.pacing.realtime {
            rows.push((
                "deadline misses".to_owned(),
                format!(
                    "{} of {} (reply after its {} s period)",
                    self.deadline_misses, self.steps, self.sample_time
                ),
            ));
        }
        rows
    }
}
