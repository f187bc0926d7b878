//! A session of the service as the plant's controller: what `pendubot run
//! --controller zenoh|iceoryx2` drives, over protocol v2. In lockstep
//! ([`lockstep::ControllerLink`]) it waits for every reply, optionally paced at
//! the sample rate of wall time (`--realtime`); as a rig ([`lockstep::RigLink`],
//! `--rig`) it sends and takes the reply only if it comes by the deadline,
//! telling the service at the next step which torque was applied.

use std::time::{Duration, Instant};

use adrc::{Measurement, Sample};
use lockstep::{ControllerLink, ExperimentConfig, LinkError, RealtimeStats, RigLink};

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
    /// The τ1 of the last reply: the torque applied over the sample before, in
    /// lockstep (which applies every reply).
    last_tau1: f64,
    /// `--realtime`: replies after their period (a rig's misses are
    /// `lockstep::run_rig`'s to count: it decides what is applied).
    deadline_misses: u64,
    consecutive_misses: u64,
    max_consecutive_misses: u64,
}

impl ServiceLink {
    /// Starts a v2 session with the experiment's controller and schedule on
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
            controller: Some(config.controller.clone()),
            trajectory: config.trajectory.clone(),
            ..ResetParameters::default()
        };
        client.reset_v2(&params).map_err(|e| match e {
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
            last_tau1: 0.0,
            deadline_misses: 0,
            consecutive_misses: 0,
            max_consecutive_misses: 0,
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

    fn count(&mut self, missed: bool) {
        if missed {
            self.deadline_misses += 1;
            self.consecutive_misses += 1;
            self.max_consecutive_misses = self.max_consecutive_misses.max(self.consecutive_misses);
        } else {
            self.consecutive_misses = 0;
        }
    }
}

impl ControllerLink for ServiceLink {
    fn exchange(&mut self, k: u64, t: f64, m: Measurement) -> Result<Sample, LinkError> {
        let slot = self.pacing.realtime.then(|| self.pace(k));
        let r = self.client.step_v2(k, t, m.theta1, m.theta2, self.last_tau1)?;
        self.last_tau1 = r.tau1;
        // Paced: the reply must come within the sample period that began at the slot.
        let late = slot.is_some_and(|slot| Instant::now() > slot + Duration::from_secs_f64(self.sample_time));
        self.count(late);
        Ok(r.sample())
    }

    fn report(&self) -> Vec<(String, String)> {
        self.rows()
    }

    fn realtime_stats(&self) -> Option<RealtimeStats> {
        self.pacing.realtime.then(|| self.stats())
    }
}

impl RigLink for ServiceLink {
    fn send(&mut self, k: u64, t: f64, m: Measurement, applied_previous: f64) -> Result<(), LinkError> {
        Ok(self.client.send_v2(k, t, m.theta1, m.theta2, applied_previous)?)
    }

    fn receive_by(&mut self, k: u64, deadline: Instant) -> Result<Option<Sample>, LinkError> {
        Ok(self.client.receive_v2(k, deadline)?.map(|r| r.sample()))
    }

    fn report(&self) -> Vec<(String, String)> {
        self.rows()
    }
}

impl Drop for ServiceLink {
    /// Releases the session: the instance is free for the next run at once.
    fn drop(&mut self) {
        if self.client.session() != 0 {
            // Best effort: a server that is gone frees the session on its own.
            let _ = self.client.release_v2();
        }
    }
}

impl ServiceLink {
    /// `--realtime`'s deadlines and the round trips (a paced run waits: no
    /// fallback).
    fn stats(&self) -> RealtimeStats {
        let s = self.client.round_trips().summary();
        RealtimeStats {
            deadline_misses: self.deadline_misses,
            max_consecutive_misses: self.max_consecutive_misses,
            fallback_steps: 0,
            rtt_p50_us: s.p50_us,
            rtt_p99_us: s.p99_us,
            rtt_max_us: s.max_us,
        }
    }

    /// The round trips for the summary (the deadlines are metrics.json's).
    fn rows(&self) -> Vec<(String, String)> {
        let s = self.client.round_trips().summary();
        vec![
            (format!("{} round trips", self.transport), s.count.to_string()),
            (
                "round trip p50 / p99".to_owned(),
                format!("{:.1} us / {:.1} us", s.p50_us, s.p99_us),
            ),
            (
                "round trip p99.9 / max".to_owned(),
                format!("{:.1} us / {:.1} us", s.p999_us, s.max_us),
            ),
        ]
    }
}
