//! `--controller zenoh|iceoryx2`: the bundled plant drives a running
//! `pendubot-adrc-service` in lockstep through the service's client library,
//! optionally paced at the sample rate of wall time (`--realtime`).

use std::time::{Duration, Instant};

use adrc::{Measurement, Sample};
use clap::Args;
use plant::{ControllerLink, ExperimentConfig, LinkError};
use service::client::{Iceoryx2Transport, ZenohTransport};
use service::iox::Iceoryx2Options;
use service::zenoh_config::ZenohOptions;
use service::{ResetParameters, ServiceClient, Transport};

use crate::link::Link;

/// Options of `--controller zenoh|iceoryx2`.
#[derive(Debug, Clone, Args)]
pub struct ServiceArgs {
    /// Controller instance to drive (`pendubot-adrc-service --instance NAME`).
    #[arg(long, default_value = "default")]
    pub instance: String,
    /// zenoh endpoint of the service, repeatable (default tcp/127.0.0.1:7447).
    #[arg(long)]
    pub connect: Vec<String>,
    /// zenoh JSON5 configuration file for the client session.
    #[arg(long)]
    pub zenoh_config: Option<std::path::PathBuf>,
    /// Offer zenoh's low-latency transport (used if the service offers it too).
    #[arg(long)]
    pub zenoh_lowlatency: bool,
    /// Pace the plant at the sample rate of wall time and count deadline misses.
    #[arg(long)]
    pub realtime: bool,
    /// A request without a reply fails after this long (s).
    #[arg(long, default_value_t = 2.0)]
    pub service_timeout: f64,
    /// iceoryx2 prefix (the service's --iceoryx2-prefix).
    #[arg(long)]
    pub iceoryx2_prefix: Option<String>,
    /// Spin instead of blocking while waiting for replies (both transports; one
    /// core busy).
    #[arg(long)]
    pub busy_poll: bool,
}

/// A service client as the plant's controller link.
pub struct ServiceLink {
    client: ServiceClient,
    transport: &'static str,
    realtime: bool,
    busy_poll: bool,
    sample_time: f64,
    start: Option<Instant>,
    deadline_misses: u64,
    steps: u64,
}

fn timeout(args: &ServiceArgs) -> Result<Duration, String> {
    Duration::try_from_secs_f64(args.service_timeout)
        .ok()
        .filter(|d| !d.is_zero())
        .ok_or_else(|| format!("--service-timeout must be positive, got {}", args.service_timeout))
}

impl ServiceLink {
    /// Connects over zenoh and starts a session with the experiment's controller.
    pub fn zenoh(args: &ServiceArgs, config: &ExperimentConfig) -> Result<Self, String> {
        let options = ZenohOptions {
            config_file: args.zenoh_config.clone(),
            connect: args.connect.clone(),
            lowlatency: args.zenoh_lowlatency,
            busy_poll: args.busy_poll,
            ..ZenohOptions::default()
        };
        let t =
            ZenohTransport::connect(&options, &args.instance, timeout(args)?).map_err(|e| e.to_string())?;
        Self::start(Box::new(t), "zenoh", args, config)
    }

    /// Connects over iceoryx2 and starts a session with the experiment's controller.
    pub fn iceoryx2(args: &ServiceArgs, config: &ExperimentConfig) -> Result<Self, String> {
        let options = Iceoryx2Options {
            prefix: args.iceoryx2_prefix.clone(),
            busy_poll: args.busy_poll,
        };
        let t = Iceoryx2Transport::connect(&options, &args.instance, timeout(args)?)
            .map_err(|e| e.to_string())?;
        Self::start(Box::new(t), "iceoryx2", args, config)
    }

    fn start(
        transport: Box<dyn Transport + Send>,
        name: &'static str,
        args: &ServiceArgs,
        config: &ExperimentConfig,
    ) -> Result<Self, String> {
        let mut client = ServiceClient::new(transport);
        let params = ResetParameters {
            version: None,
            controller: Some(config.controller.clone()),
            trajectory: config.trajectory.clone(),
        };
        client
            .reset(&params)
            .map_err(|e| format!("instance {}: {e}", args.instance))?;
        Ok(Self {
            client,
            transport: name,
            realtime: args.realtime,
            busy_poll: args.busy_poll,
            sample_time: config.controller.sample_time,
            start: None,
            deadline_misses: 0,
            steps: 0,
        })
    }

    /// Waits until sample `k`'s slot begins (spinning all the way with
    /// `--busy-poll`).
    fn pace(&mut self, k: u64) -> Instant {
        let start = *self.start.get_or_insert_with(Instant::now);
        let slot = start + Duration::from_secs_f64(adrc::sample_instant(k, self.sample_time));
        service::pacing::wait_until(slot, self.busy_poll);
        slot
    }
}

impl ControllerLink for ServiceLink {
    fn exchange(&mut self, k: u64, t: f64, m: Measurement) -> Result<Sample, LinkError> {
        let slot = self.realtime.then(|| self.pace(k));
        let r = self.client.step(k, t, m.theta1, m.theta2)?;
        if let Some(slot) = slot {
            // The reply must come within the sample period that began at the slot.
            if Instant::now() > slot + Duration::from_secs_f64(self.sample_time) {
                self.deadline_misses += 1;
            }
        }
        self.steps += 1;
        Ok(Sample {
            tau1: r.tau1,
            flat_output: r.flat_output,
            flat_reference: r.flat_reference,
            tracking_error: r.tracking_error,
            disturbance_estimate: r.disturbance_estimate,
        })
    }
}

impl Link for ServiceLink {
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
        if self.realtime {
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
